// Python bindings of the fast view (view/HeightfieldView.h, paper §4.2-4.3): the clay seen along
// a grid axis as a heightfield, kept up to date incrementally.
#include "Bindings.h"
#include "Conversions.h"

#include "vdbclay/view/HeightfieldView.h"

#include <pybind11/stl.h>

#include <optional>
#include <string>
#include <tuple>

namespace vdbclay_python {

namespace {

using vdbclay::HeightfieldView;

/// A view holds the Python clay it watches, so the clay lives as long as the view; its calls
/// take the clay's lock, as the clay's own calls do.
struct PyHeightfieldView {
    py::object clayObject;
    PyClay* clay;
    std::unique_ptr<HeightfieldView> view;

    template <typename Call>
    auto locked(Call&& call)
    {
        return withClay(*clay, [&](vdbclay::Clay&) { return call(*view); });
    }
};

} // namespace
} // namespace vdbclay_python

VDBCLAY_REQUIRE_CONSTRUCTED(vdbclay_python::PyHeightfieldView)

namespace vdbclay_python {
namespace {

py::dict toDict(const vdbclay::HeightfieldStats& s)
{
    return py::dict("full_scan"_a = s.fullScan, "rows"_a = s.rows, "rows_touched"_a = s.rowsTouched,
                    "rows_searched"_a = s.rowsSearched, "rows_changed"_a = s.rowsChanged, "cells_read"_a = s.cellsRead,
                    "boxes"_a = s.boxes, "ms"_a = s.milliseconds);
}

py::tuple toTuple(const openvdb::Coord& c) { return py::make_tuple(c.x(), c.y(), c.z()); }

/// The view's geometry: rows, their cells and its domain.
void bindHeightfieldGeometry(py::class_<PyHeightfieldView>& cls)
{
    cls.def("row_start",
             [](PyHeightfieldView& self, int px, int py) {
                 auto [start, w, h] = self.locked([&](HeightfieldView& v) {
                     const bool inside = px >= 0 && py >= 0 && px < v.width() && py < v.height();
                     return std::make_tuple(inside ? std::optional(v.rowStart(px, py)) : std::nullopt, v.width(),
                                            v.height());
                 });
                 if (!start)
                     throw py::value_error("pixel (" + std::to_string(px) + ", " + std::to_string(py)
                                           + ") is outside the " + std::to_string(w) + " x " + std::to_string(h)
                                           + " heightfield");
                 return toTuple(*start);
             },
             "px"_a, "py"_a, "Index (i, j, k) of the cell nearest the camera in the row of pixel (px, py).")
        .def_property_readonly("row_step", [](PyHeightfieldView& self) { return toTuple(self.view->rowStep()); },
                               "Index step along a row, away from the camera.")
        // Read under the clay's lock: an update on another thread may be growing the domain.
        .def_property_readonly("row_length", [](PyHeightfieldView& self) { return self.locked([](HeightfieldView& v) { return v.rowLength(); }); })
        .def_property_readonly("width", [](PyHeightfieldView& self) { return self.locked([](HeightfieldView& v) { return v.width(); }); })
        .def_property_readonly("height", [](PyHeightfieldView& self) { return self.locked([](HeightfieldView& v) { return v.height(); }); })
        .def_property_readonly("axis", [](PyHeightfieldView& self) { return vdbclay::toString(self.view->axis()); })
        .def_property_readonly(
            "domain",
            [](PyHeightfieldView& self) -> py::object {
                const auto box = self.locked([](HeightfieldView& v) { return v.domain(); });
                if (box.empty()) return py::none();
                return py::make_tuple(toTuple(box.min()), toTuple(box.max()));
            },
            "Inclusive index box (min, max) the rows cover, None while the clay is empty.")
        .def_property_readonly("clay", [](PyHeightfieldView& self) { return self.clayObject; });;
}

} // namespace

void bindHeightfieldView(py::module_& m)
{
    py::class_<PyHeightfieldView> cls(
        m, "HeightfieldView",
        "The clay seen along a grid axis as a heightfield (Dewaele & Cani 2003, section 4.2): each row's first "
        "node at or above iso, the crossing by linear interpolation; update() brings only the rows the clay's "
        "changes cross up to date through each row's znear/zfar cache (section 4.3).");
    cls.def(py::init([](py::object clayObject, const std::string& axis, int margin, double maxJump, int refine) {
                 auto& clay = clayArgument(clayObject, "HeightfieldView");
                 vdbclay::HeightfieldSettings s;
                 s.margin = margin;
                 s.maxJump = maxJump;
                 s.refine = refine;
                 const vdbclay::ViewAxis a = vdbclay::parseViewAxis(axis);
                 auto view = withClay(clay, [&](vdbclay::Clay& c) { return std::make_unique<HeightfieldView>(c, a, s); });
                 return PyHeightfieldView{clayObject, &clay, std::move(view)};
             }),
             "clay"_a, "axis"_a = "z", "margin"_a = 8, "max_jump"_a = 2.0, "refine"_a = 4,
             "clay: the Clay to view (kept alive by the view). axis: the side the camera looks from, 'z' or '+z' "
             "(above, looking down), '-z', 'x', '-x', 'y', '-y'. margin >= 1: cells kept around the clay. "
             "max_jump > 0 (voxels): points whose depths differ more are never joined. refine in [1, 16]: rays "
             "per cell side where the depth varies quickly.")
        .def("update", [](PyHeightfieldView& self) { return toDict(self.locked([](HeightfieldView& v) { return v.update(); })); },
             "Applies the changes since the last update (the first scans every row). Returns the figures: "
             "full_scan, rows, rows_touched, rows_searched, rows_changed, cells_read, boxes, ms.")
        .def("rebuild", [](PyHeightfieldView& self) { return toDict(self.locked([](HeightfieldView& v) { return v.rebuild(); })); },
             "Forgets the cache and searches every row from the camera (the full scan); returns the figures.")
        .def(
            "depth",
            [](PyHeightfieldView& self) {
                auto [values, h, w] = self.locked(
                    [](HeightfieldView& v) { return std::make_tuple(v.depth(), v.height(), v.width()); });
                return copyToArray(values, {h, w});
            },
            "(height, width) float32: the world coordinate along the axis where each row meets the surface, NaN "
            "where it holds no clay. Row 0 is the top of the picture.")
        .def(
            "first_nodes",
            [](PyHeightfieldView& self) {
                auto [values, h, w] = self.locked(
                    [](HeightfieldView& v) { return std::make_tuple(v.firstNodes(), v.height(), v.width()); });
                return copyToArray(values, {h, w});
            },
            "(height, width) int32: index along each row (0 nearest the camera) of its first node at or above "
            "iso, row_length where there is none.")
        .def(
            "image",
            [](PyHeightfieldView& self) {
                auto [rgb, h, w] = self.locked(
                    [](HeightfieldView& v) { return std::make_tuple(v.image(), v.height(), v.width()); });
                return copyToArray(rgb, {h, w, 3});
            },
            "(height, width, 3) uint8: the heightfield shaded from its slopes, one pixel per row.")
        .def("mesh", [](PyHeightfieldView& self) { return self.locked([](HeightfieldView& v) { return v.mesh(); }); },
             "The heightfield as a Mesh (world units, counter-clockwise seen from the camera): triangles only "
             "between points of nearby depth, extra rays where the depth varies quickly.");
    bindHeightfieldGeometry(cls);
}

} // namespace vdbclay_python
