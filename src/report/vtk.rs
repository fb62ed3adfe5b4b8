//! VTK XML files for ParaView: one unstructured grid (.vtu) per frame, with the disc centres as
//! points (z = 0), a vertex cell per disc and a line cell per bond, and a .pvd collection that
//! plays the frames in time order.
//!
//! Point data: `material` (0 aggregate, 1 mastic, 2 steel), `particle` (aggregate particle, −1
//! for other discs), `radius_m`. Cell data: `cell_kind` (0 disc, 1 mastic–mastic bond, 2
//! mastic–aggregate bond), `damage` (0..1, 1 once broken), `status` (−1 disc, 0 intact,
//! 1 broken in tension, 2 broken in shear) and `force_n` (magnitude of the bond force).
//! Coordinates are in metres.

use std::fmt::Write;

use crate::model::links::{BondStatus, LinkKind};
use crate::model::view::{Frame, Geometry};

/// VTK cell type of a single point.
pub const VTK_VERTEX: u8 = 1;
/// VTK cell type of a two-point line.
pub const VTK_LINE: u8 = 3;

/// The grid of one frame as a .vtu document.
pub fn vtu(geometry: &Geometry, frame: &Frame) -> String {
    let discs = geometry.materials.len();
    let bonds = geometry.bonds.len();
    let mut out = String::new();
    out.push_str("<?xml version=\"1.0\"?>\n");
    out.push_str(
        "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n",
    );
    out.push_str("<UnstructuredGrid>\n");
    let _ = writeln!(
        out,
        "<Piece NumberOfPoints=\"{discs}\" NumberOfCells=\"{}\">",
        discs + bonds
    );

    out.push_str("<Points>\n");
    data_array(
        &mut out,
        "Float32",
        "position_m",
        3,
        frame.positions.iter().flat_map(|p| [p[0], p[1], 0.0]),
    );
    out.push_str("</Points>\n");

    out.push_str("<Cells>\n");
    let connectivity = (0..discs as u64).chain(
        geometry
            .bonds
            .iter()
            .flat_map(|&(i, j)| [u64::from(i), u64::from(j)]),
    );
    data_array(&mut out, "Int64", "connectivity", 1, connectivity);
    let offsets = (1..=discs as u64).chain((1..=bonds as u64).map(|k| discs as u64 + 2 * k));
    data_array(&mut out, "Int64", "offsets", 1, offsets);
    let types = std::iter::repeat_n(VTK_VERTEX, discs).chain(std::iter::repeat_n(VTK_LINE, bonds));
    data_array(&mut out, "UInt8", "types", 1, types);
    out.push_str("</Cells>\n");

    out.push_str("<PointData Scalars=\"material\">\n");
    data_array(
        &mut out,
        "Int32",
        "material",
        1,
        geometry.materials.iter().map(|&m| m as i32),
    );
    data_array(
        &mut out,
        "Int64",
        "particle",
        1,
        geometry.particle_of.iter().map(|p| p.map_or(-1, i64::from)),
    );
    data_array(
        &mut out,
        "Float64",
        "radius_m",
        1,
        std::iter::repeat_n(geometry.disc_radius_m, discs),
    );
    out.push_str("</PointData>\n");

    out.push_str("<CellData Scalars=\"damage\">\n");
    let kinds = std::iter::repeat_n(0, discs).chain(geometry.bond_kinds.iter().map(|k| match k {
        LinkKind::MasticMastic => 1,
        LinkKind::MasticAggregate => 2,
    }));
    data_array(&mut out, "Int32", "cell_kind", 1, kinds);
    let damage = std::iter::repeat_n(0.0, discs).chain(frame.bond_damage.iter().copied());
    data_array(&mut out, "Float32", "damage", 1, damage);
    let status = std::iter::repeat_n(-1, discs).chain(frame.bond_status.iter().map(|s| match s {
        BondStatus::Intact => 0,
        BondStatus::BrokenTension => 1,
        BondStatus::BrokenShear => 2,
    }));
    data_array(&mut out, "Int32", "status", 1, status);
    let force = std::iter::repeat_n(0.0, discs).chain(frame.bond_force_n.iter().copied());
    data_array(&mut out, "Float32", "force_n", 1, force);
    out.push_str("</CellData>\n");

    out.push_str("</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    out
}

/// One ascii DataArray; `components` values per tuple, one tuple per line.
fn data_array<T: std::fmt::Display>(
    out: &mut String,
    kind: &str,
    name: &str,
    components: usize,
    values: impl Iterator<Item = T>,
) {
    let _ = writeln!(
        out,
        "<DataArray type=\"{kind}\" Name=\"{name}\" NumberOfComponents=\"{components}\" format=\"ascii\">"
    );
    for (k, v) in values.enumerate() {
        let _ = write!(out, "{v}");
        out.push(if (k + 1).is_multiple_of(components) {
            '\n'
        } else {
            ' '
        });
    }
    out.push_str("</DataArray>\n");
}

/// A .pvd collection of (time in s, .vtu file relative to the .pvd) entries.
pub fn pvd(entries: &[(f64, String)]) -> String {
    let mut out = String::new();
    out.push_str("<?xml version=\"1.0\"?>\n");
    out.push_str("<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n");
    out.push_str("<Collection>\n");
    for (time, file) in entries {
        let _ = writeln!(
            out,
            "<DataSet timestep=\"{time:e}\" group=\"\" part=\"0\" file=\"{}\"/>",
            super::crackmap_svg::escape(file)
        );
    }
    out.push_str("</Collection>\n</VTKFile>\n");
    out
}
