// Parameters as data for a layer whose settings are a plain struct: a table binds each member to
// its description once, and ParameterisedLayer implements Layer's parameters(), param() and
// setParam() from it. A layer then writes one line per parameter, not a getter and a setter.
#pragma once

#include "vdbclay/scene/Layer.h"

#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace vdbclay {

template<typename Params>
class ParamTable {
public:
    /// A real member in [min, max] (open at an end so marked).
    ParamTable& real(std::string name, double Params::*member, double min, double max, std::string doc,
                     bool minOpen = false, bool maxOpen = false)
    {
        ParamSpec spec{std::move(name), ParamType::Real, Params{}.*member, min, max, minOpen, maxOpen, {}, std::move(doc)};
        return add(std::move(spec), [member](const Params& p) { return ParamValue(p.*member); },
                   [member](Params& p, const ParamValue& v) { p.*member = std::get<double>(v); });
    }
    /// A whole-number member (any integral type) in [min, max].
    template<typename Int>
    ParamTable& integer(std::string name, Int Params::*member, double min, double max, std::string doc)
    {
        ParamSpec spec{std::move(name), ParamType::Integer, std::int64_t(Params{}.*member), min, max, false, false, {},
                       std::move(doc)};
        return add(std::move(spec), [member](const Params& p) { return ParamValue(std::int64_t(p.*member)); },
                   [member](Params& p, const ParamValue& v) { p.*member = Int(std::get<std::int64_t>(v)); });
    }
    ParamTable& flag(std::string name, bool Params::*member, std::string doc)
    {
        ParamSpec spec{std::move(name), ParamType::Boolean, Params{}.*member, 0, 1, false, false, {}, std::move(doc)};
        return add(std::move(spec), [member](const Params& p) { return ParamValue(p.*member); },
                   [member](Params& p, const ParamValue& v) { p.*member = std::get<bool>(v); });
    }
    /// An enumeration member, by the names of its values.
    template<typename Enum>
    ParamTable& choice(std::string name, Enum Params::*member, std::vector<std::pair<std::string, Enum>> names,
                       std::string doc)
    {
        ParamSpec spec{std::move(name), ParamType::Choice, std::string(), 0, 0, false, false, {}, std::move(doc)};
        for (const auto& [text, value] : names) {
            spec.choices.push_back(text);
            if (value == Params{}.*member) spec.defaultValue = text;
        }
        return add(std::move(spec),
                   [member, names](const Params& p) {
                       for (const auto& [text, value] : names)
                           if (value == p.*member) return ParamValue(text);
                       return ParamValue(std::string("?"));
                   },
                   [member, names](Params& p, const ParamValue& v) {
                       for (const auto& [text, value] : names)
                           if (text == std::get<std::string>(v)) p.*member = value;
                   });
    }

    std::vector<ParamSpec> specs() const
    {
        std::vector<ParamSpec> out;
        for (const Entry& e : mEntries) out.push_back(e.spec);
        return out;
    }
    ParamValue get(const Params& params, const std::string& name) const { return entry(name).get(params); }
    /// `value` must have passed the spec's check.
    void set(Params& params, const std::string& name, const ParamValue& value) const { entry(name).set(params, value); }

private:
    struct Entry {
        ParamSpec spec;
        std::function<ParamValue(const Params&)> get;
        std::function<void(Params&, const ParamValue&)> set;
    };
    ParamTable& add(ParamSpec spec, std::function<ParamValue(const Params&)> get,
                    std::function<void(Params&, const ParamValue&)> set)
    {
        mEntries.push_back({std::move(spec), std::move(get), std::move(set)});
        return *this;
    }
    const Entry& entry(const std::string& name) const
    {
        for (const Entry& e : mEntries)
            if (e.spec.name == name) return e;
        throw InvalidArgument("no parameter \"" + name + "\"");
    }
    std::vector<Entry> mEntries;
};

/// A layer whose settings are a Params struct described by a ParamTable.
template<typename Params>
class ParameterisedLayer : public Layer {
public:
    std::vector<ParamSpec> parameters() const override { return table().specs(); }
    ParamValue param(const std::string& name) const override { return table().get(mParams, findParam(name).name); }
    void setParam(const std::string& name, const ParamValue& value) override
    {
        const ParamSpec spec = findParam(name);
        Params next = mParams;
        table().set(next, spec.name, spec.check(this->name(), value));
        setParams(next);
    }
    const Params& params() const { return mParams; }
    /// Checks the whole set (check()) and keeps it; throws and keeps the old one when refused.
    void setParams(const Params& params)
    {
        check(params);
        mParams = params;
    }

protected:
    /// The description of every parameter; one table for all the layer's instances.
    virtual const ParamTable<Params>& table() const = 0;
    /// The layer's own checks (across parameters, or beyond a range); throws InvalidArgument.
    virtual void check(const Params&) const {}

private:
    Params mParams{};
};

} // namespace vdbclay
