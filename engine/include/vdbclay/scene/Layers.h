// The paper's three layers as pipeline stages: thin adapters from the scene's context to the
// free functions that implement them (§3.1, §3.2, §3.3), each holding its parameters.
#pragma once

#include "vdbclay/layers/large_scale_displacement/LargeScaleDisplacement.h"
#include "vdbclay/scene/Layer.h"
#include "vdbclay/layers/mass_conservation/MassConservation.h"
#include "vdbclay/layers/surface_tension/SurfaceTension.h"

namespace vdbclay {

class LargeScaleDisplacementLayer final : public Layer {
public:
    explicit LargeScaleDisplacementLayer(const LargeScaleParams& params = {});
    std::string name() const override { return "large_scale_displacement"; }
    void apply(LayerContext& context) override;
    LargeScaleParams& params() { return mParams; }
    /// Validates and sets the parameters (throws InvalidArgument, leaving them unchanged).
    void setParams(const LargeScaleParams& params);

private:
    LargeScaleParams mParams;
};

class MassConservationLayer final : public Layer {
public:
    explicit MassConservationLayer(const MassConservationParams& params = {});
    std::string name() const override { return "mass_conservation"; }
    void apply(LayerContext& context) override;
    const MassConservationParams& params() const { return mParams; }
    void setParams(const MassConservationParams& params);

private:
    MassConservationParams mParams;
    bool mExcessCarried = true; // the last run left excess (or there was none): scan the clay
};

class SurfaceTensionLayer final : public Layer {
public:
    explicit SurfaceTensionLayer(const SurfaceTensionParams& params = {});
    std::string name() const override { return "surface_tension"; }
    void apply(LayerContext& context) override;
    const SurfaceTensionParams& params() const { return mParams; }
    void setParams(const SurfaceTensionParams& params);

private:
    SurfaceTensionParams mParams;
};

} // namespace vdbclay
