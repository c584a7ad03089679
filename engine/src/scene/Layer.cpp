#include "vdbclay/scene/Layer.h"

#include <cmath>
#include <optional>
#include <sstream>

namespace vdbclay {

namespace {

std::string number(double v)
{
    if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
    std::ostringstream s;
    s.precision(17);
    s << v;
    return s.str();
}

bool inRange(const ParamSpec& spec, double v)
{
    if (std::isnan(v)) return false;
    const bool aboveMin = spec.minOpen ? v > spec.min : v >= spec.min;
    const bool belowMax = spec.maxOpen ? v < spec.max : v <= spec.max;
    return aboveMin && belowMax;
}

/// The value as a number, when it is one (a Boolean or a Choice is not).
std::optional<double> asNumber(const ParamValue& value)
{
    if (const auto* d = std::get_if<double>(&value)) return *d;
    if (const auto* i = std::get_if<std::int64_t>(&value)) return double(*i);
    return std::nullopt;
}

const char* typeName(ParamType type)
{
    switch (type) {
    case ParamType::Real: return "a number";
    case ParamType::Integer: return "a whole number";
    case ParamType::Boolean: return "true or false";
    case ParamType::Choice: return "a name";
    }
    return "a value";
}

} // namespace

std::string toString(const ParamValue& value)
{
    if (const auto* d = std::get_if<double>(&value)) return number(*d);
    if (const auto* i = std::get_if<std::int64_t>(&value)) return std::to_string(*i);
    if (const auto* b = std::get_if<bool>(&value)) return *b ? "true" : "false";
    return std::get<std::string>(value);
}

std::string ParamSpec::allowed() const
{
    switch (type) {
    case ParamType::Boolean: return "true or false";
    case ParamType::Choice: {
        std::string text = "one of";
        for (std::size_t i = 0; i < choices.size(); ++i) text += (i ? ", " : " ") + choices[i];
        return text;
    }
    default:
        return std::string(minOpen ? "(" : "[") + number(min) + ", " + number(max) + (maxOpen ? ")" : "]");
    }
}

ParamValue ParamSpec::check(const std::string& layerName, const ParamValue& value) const
{
    const auto refuse = [&](const std::string& why) {
        return InvalidArgument("layer \"" + layerName + "\": parameter " + name + " " + why + " (allowed: "
                               + allowed() + ")");
    };
    switch (type) {
    case ParamType::Boolean:
        if (!std::holds_alternative<bool>(value)) throw refuse("must be true or false");
        return value;
    case ParamType::Choice: {
        const auto* s = std::get_if<std::string>(&value);
        if (!s) throw refuse("must be a name");
        for (const std::string& c : choices)
            if (c == *s) return value;
        throw refuse("cannot be \"" + *s + "\"");
    }
    default: break;
    }
    const std::optional<double> v = asNumber(value);
    if (!v) throw refuse(std::string("must be ") + typeName(type));
    if (!inRange(*this, *v)) throw refuse("cannot be " + number(*v));
    if (type == ParamType::Real) return *v;
    if (std::floor(*v) != *v || std::abs(*v) > 9.0e15) throw refuse("must be a whole number, not " + number(*v));
    return std::int64_t(*v);
}

void LayerReport::merge(const Counter& counter)
{
    for (Counter& c : mCounters)
        if (c.name == counter.name) {
            c.value = counter.summed ? c.value + counter.value : counter.value;
            return;
        }
    mCounters.push_back(counter);
}

double LayerReport::value(const std::string& name) const
{
    for (const Counter& c : mCounters)
        if (c.name == name) return c.value;
    return 0.0;
}

ParamSpec Layer::findParam(const std::string& name) const
{
    const std::vector<ParamSpec> specs = parameters();
    std::string known;
    for (const ParamSpec& spec : specs) {
        if (spec.name == name) return spec;
        known += (known.empty() ? "" : ", ") + spec.name;
    }
    throw InvalidArgument("layer \"" + this->name() + "\" has no parameter \"" + name + "\" ("
                          + (known.empty() ? "it has none" : "it has " + known) + ")");
}

ParamValue Layer::param(const std::string& name) const
{
    findParam(name);
    throw InvalidArgument("layer \"" + this->name() + "\" does not say the value of " + name);
}

void Layer::setParam(const std::string& name, const ParamValue&)
{
    findParam(name);
    throw InvalidArgument("layer \"" + this->name() + "\" does not let " + name + " be set");
}

} // namespace vdbclay
