//! VTK XML frames: one `.vtp` (PolyData) per frame and a `.pvd` collection that ParaView opens
//! as a time series.
//!
//! A frame holds the sphere centres as points with one vertex cell each, and per-sphere point
//! data: `radius`, `velocity` (3), `angular_velocity` (3), `dissipated_energy` (the sphere's
//! energy account, `kahan_value(energy.acc)`, J; it includes the sphere's share of what its
//! springs hold now), `body_dissipated_energy` (Σ over the sphere's body, J),
//! `elastic_energy` (that share, J), `body`, `material`, `active` and `contacts`
//! (sphere + wall contacts now). Field data: `TimeValue` (s, which ParaView shows) and `step`
//! (and `concrete_material` in scenes with concrete: [`frame_xml_with`]).
//!
//! Arrays are inline binary (`format="binary"`, `header_type="UInt64"`): base64 of one stream
//! holding a little-endian UInt64 byte count followed by the little-endian values, which is the
//! layout `vtkXMLWriter` writes for uncompressed inline data.

use std::fmt::Write as _;
use std::path::Path;

use super::base64;
use crate::backend::Snapshot;
use crate::dem::types::kahan_value;
use crate::error::{Error, Result};

/// File name of frame `index` inside `frames/`: `frame_00042.vtp`.
pub fn frame_name(index: usize) -> String {
    format!("frame_{index:05}.vtp")
}

/// One point-data or points array, already as little-endian bytes.
struct Array<'a> {
    vtk_type: &'static str,
    name: Option<&'a str>,
    components: usize,
    /// `NumberOfTuples`, required on field-data arrays.
    tuples: Option<usize>,
    bytes: Vec<u8>,
}

fn le_f32<I: IntoIterator<Item = f32>>(it: I) -> Vec<u8> {
    it.into_iter().flat_map(f32::to_le_bytes).collect()
}
fn le_f64<I: IntoIterator<Item = f64>>(it: I) -> Vec<u8> {
    it.into_iter().flat_map(f64::to_le_bytes).collect()
}
fn le_u32<I: IntoIterator<Item = u32>>(it: I) -> Vec<u8> {
    it.into_iter().flat_map(u32::to_le_bytes).collect()
}
fn le_i64<I: IntoIterator<Item = i64>>(it: I) -> Vec<u8> {
    it.into_iter().flat_map(i64::to_le_bytes).collect()
}

fn push_array(out: &mut String, indent: &str, a: &Array) {
    let _ = write!(out, "{indent}<DataArray type=\"{}\"", a.vtk_type);
    if let Some(n) = a.name {
        let _ = write!(out, " Name=\"{n}\"");
    }
    if a.components != 1 {
        let _ = write!(out, " NumberOfComponents=\"{}\"", a.components);
    }
    if let Some(t) = a.tuples {
        let _ = write!(out, " NumberOfTuples=\"{t}\"");
    }
    out.push_str(" format=\"binary\">\n");
    out.push_str(indent);
    out.push_str("  ");
    let mut stream = Vec::with_capacity(8 + a.bytes.len());
    stream.extend_from_slice(&(a.bytes.len() as u64).to_le_bytes());
    stream.extend_from_slice(&a.bytes);
    base64::encode_into(&stream, out);
    out.push('\n');
    let _ = writeln!(out, "{indent}</DataArray>");
}

/// The `.vtp` document for a snapshot at simulated time `time_s`.
pub fn frame_xml(snap: &Snapshot, time_s: f64) -> String {
    frame_xml_with(snap, time_s, None)
}

/// What a frame of a scene with concrete adds: γ_f per sphere (0 for other spheres) and the
/// concrete's material index.
#[derive(Clone, Copy, Debug)]
pub struct ConcreteArrays<'a> {
    pub gamma: &'a [f64],
    pub material: u32,
}

/// The `.vtp` document with the concrete arrays when `concrete` is given: point data
/// `abrasion_energy` (the sphere's Σ ΔE_nm from the contacts that feed abrasion, J) and
/// `fracture_ratio` (γ_f), field data `concrete_material` (UInt32, the material index of the
/// concrete spheres, so a reader of the frame alone — `cdema plot` — tells concrete from gravel).
pub fn frame_xml_with(snap: &Snapshot, time_s: f64, concrete: Option<ConcreteArrays>) -> String {
    let gamma = concrete.map(|c| c.gamma);
    let n = snap.spheres.len();
    let sp = &snap.spheres;
    // Energy accounts may be missing in a hand-made snapshot: pad with zeros.
    let energy = |i: usize| snap.energy.get(i).copied().unwrap_or_default();
    let body_energy = crate::dem::energy::body_accounts(snap);
    let mut point_data = vec![
        Array {
            vtk_type: "Float32",
            name: Some("radius"),
            components: 1,
            tuples: None,
            bytes: le_f32(sp.iter().map(|s| s.pos_r[3])),
        },
        Array {
            vtk_type: "Float32",
            name: Some("velocity"),
            components: 3,
            tuples: None,
            bytes: le_f32(sp.iter().flat_map(|s| [s.vel_m[0], s.vel_m[1], s.vel_m[2]])),
        },
        Array {
            vtk_type: "Float32",
            name: Some("angular_velocity"),
            components: 3,
            tuples: None,
            bytes: le_f32(sp.iter().flat_map(|s| [s.omega[0], s.omega[1], s.omega[2]])),
        },
        Array {
            vtk_type: "Float64",
            name: Some("dissipated_energy"),
            components: 1,
            tuples: None,
            bytes: le_f64((0..n).map(|i| kahan_value(energy(i).acc))),
        },
        Array {
            vtk_type: "Float64",
            // The body's account: Σ over its member spheres, J.
            name: Some("body_dissipated_energy"),
            components: 1,
            tuples: None,
            bytes: le_f64(sp.iter().map(|s| body_energy.get(s.ids[0] as usize).copied().unwrap_or(0.0))),
        },
        Array {
            vtk_type: "Float32",
            name: Some("elastic_energy"),
            components: 1,
            tuples: None,
            bytes: le_f32((0..n).map(|i| energy(i).elastic)),
        },
        Array {
            vtk_type: "UInt32",
            name: Some("body"),
            components: 1,
            tuples: None,
            bytes: le_u32(sp.iter().map(|s| s.ids[0])),
        },
        Array {
            vtk_type: "UInt32",
            name: Some("material"),
            components: 1,
            tuples: None,
            bytes: le_u32(sp.iter().map(|s| s.ids[1])),
        },
        Array {
            vtk_type: "UInt32",
            // 1 while the body is in the scene (0: not yet fed, or gone through an outflow).
            name: Some("active"),
            components: 1,
            tuples: None,
            bytes: le_u32(sp.iter().map(|s| s.ids[2])),
        },
        Array {
            vtk_type: "UInt32",
            name: Some("contacts"),
            components: 1,
            tuples: None,
            bytes: le_u32((0..n).map(|i| {
                let c = energy(i).contacts;
                (c & 0xffff) + (c >> 16)
            })),
        },
    ];
    if let Some(g) = gamma {
        point_data.push(Array {
            vtk_type: "Float64",
            name: Some("abrasion_energy"),
            components: 1,
            tuples: None,
            bytes: le_f64((0..n).map(|i| {
                snap.wear.get(i).map_or(0.0, |w| crate::dem::types::kahan_value(w.abrasion))
            })),
        });
        point_data.push(Array {
            vtk_type: "Float64",
            name: Some("fracture_ratio"),
            components: 1,
            tuples: None,
            bytes: le_f64((0..n).map(|i| g.get(i).copied().unwrap_or(0.0))),
        });
    }
    let points = Array {
        vtk_type: "Float32",
        name: Some("Points"),
        components: 3,
        tuples: None,
        bytes: le_f32(sp.iter().flat_map(|s| s.position().map(|x| x as f32))),
    };
    let connectivity = Array {
        vtk_type: "Int64",
        name: Some("connectivity"),
        components: 1,
        tuples: None,
        bytes: le_i64(0..n as i64),
    };
    let offsets = Array {
        vtk_type: "Int64",
        name: Some("offsets"),
        components: 1,
        tuples: None,
        bytes: le_i64(1..=n as i64),
    };

    let mut out = String::with_capacity(n * 80 + 2048);
    out.push_str("<?xml version=\"1.0\"?>\n");
    out.push_str(
        "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" \
         header_type=\"UInt64\">\n",
    );
    out.push_str("  <PolyData>\n");
    // Field data of the data set (ParaView reads `TimeValue`), before the piece.
    out.push_str("    <FieldData>\n");
    push_array(
        &mut out,
        "      ",
        &Array {
            vtk_type: "Float64",
            name: Some("TimeValue"),
            components: 1,
            tuples: Some(1),
            bytes: time_s.to_le_bytes().to_vec(),
        },
    );
    push_array(
        &mut out,
        "      ",
        &Array {
            vtk_type: "UInt64",
            name: Some("step"),
            components: 1,
            tuples: Some(1),
            bytes: snap.step.to_le_bytes().to_vec(),
        },
    );
    if let Some(c) = concrete {
        push_array(
            &mut out,
            "      ",
            &Array {
                vtk_type: "UInt32",
                name: Some("concrete_material"),
                components: 1,
                tuples: Some(1),
                bytes: c.material.to_le_bytes().to_vec(),
            },
        );
    }
    out.push_str("    </FieldData>\n");
    let _ = writeln!(
        out,
        "    <Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{n}\" NumberOfLines=\"0\" \
         NumberOfStrips=\"0\" NumberOfPolys=\"0\">"
    );
    out.push_str("      <PointData Scalars=\"radius\" Vectors=\"velocity\">\n");
    for a in &point_data {
        push_array(&mut out, "        ", a);
    }
    out.push_str("      </PointData>\n");
    out.push_str("      <Points>\n");
    push_array(&mut out, "        ", &points);
    out.push_str("      </Points>\n");
    out.push_str("      <Verts>\n");
    push_array(&mut out, "        ", &connectivity);
    push_array(&mut out, "        ", &offsets);
    out.push_str("      </Verts>\n");
    out.push_str("    </Piece>\n");
    out.push_str("  </PolyData>\n");
    out.push_str("</VTKFile>\n");
    out
}

/// Write the frame of `snap` at simulated time `time_s` to `path`.
pub fn write_frame(path: &Path, snap: &Snapshot, time_s: f64) -> Result<()> {
    write_frame_with(path, snap, time_s, None)
}

/// [`write_frame`] with the concrete arrays (see [`frame_xml_with`]).
pub fn write_frame_with(path: &Path, snap: &Snapshot, time_s: f64, concrete: Option<ConcreteArrays>) -> Result<()> {
    std::fs::write(path, frame_xml_with(snap, time_s, concrete)).map_err(|e| Error::io(path, e))
}

/// Escape a string for an XML attribute value.
fn xml_attr(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c => o.push(c),
        }
    }
    o
}

/// The `.pvd` collection: `(time in s, file path relative to the .pvd)` per frame.
pub fn pvd_xml(entries: &[(f64, String)]) -> String {
    let mut out = String::with_capacity(entries.len() * 80 + 256);
    out.push_str("<?xml version=\"1.0\"?>\n");
    out.push_str("<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n");
    out.push_str("  <Collection>\n");
    for (t, file) in entries {
        // `{:e}` round-trips the f64 exactly and is a valid XML Schema double.
        let _ = writeln!(
            out,
            "    <DataSet timestep=\"{t:e}\" group=\"\" part=\"0\" file=\"{}\"/>",
            xml_attr(file)
        );
    }
    out.push_str("  </Collection>\n");
    out.push_str("</VTKFile>\n");
    out
}

/// Write the collection to `path` (through a temporary file and a rename, so a reader never
/// sees half a file while the run goes on).
pub fn write_pvd(path: &Path, entries: &[(f64, String)]) -> Result<()> {
    write_atomically(path, &pvd_xml(entries))
}

fn write_atomically(path: &Path, text: &str) -> Result<()> {
    let tmp = path.with_extension("pvd.tmp");
    std::fs::write(&tmp, text).map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

/// One dataset of a multi-part collection: `part` number, block `name` (ParaView shows it in
/// the block tree), file relative to the `.pvd`.
#[derive(Clone, Debug, PartialEq)]
pub struct PvdPart {
    pub part: u32,
    pub name: String,
    pub file: String,
}

/// A `.pvd` collection with several datasets per time: each `(time, parts)` entry becomes one
/// `<DataSet>` per part, all with the same `timestep` text. ParaView's PVD reader
/// (vtkXMLCollectionReader) groups the datasets of a timestep into one multiblock dataset, one
/// block per part (named by `name`), each read by the reader of its own file type — so a
/// `.vtp` (spheres) and a `.vti` (water) of the same time open together as one time series.
pub fn pvd_parts_xml(entries: &[(f64, Vec<PvdPart>)]) -> String {
    let mut out = String::with_capacity(entries.len() * 200 + 256);
    out.push_str("<?xml version=\"1.0\"?>\n");
    out.push_str("<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n");
    out.push_str("  <Collection>\n");
    for (t, parts) in entries {
        for p in parts {
            let _ = writeln!(
                out,
                "    <DataSet timestep=\"{t:e}\" group=\"\" part=\"{}\" name=\"{}\" file=\"{}\"/>",
                p.part,
                xml_attr(&p.name),
                xml_attr(&p.file)
            );
        }
    }
    out.push_str("  </Collection>\n");
    out.push_str("</VTKFile>\n");
    out
}

/// Write a multi-part collection ([`pvd_parts_xml`]) to `path` (temporary file and rename).
pub fn write_pvd_parts(path: &Path, entries: &[(f64, Vec<PvdPart>)]) -> Result<()> {
    write_atomically(path, &pvd_parts_xml(entries))
}
