//! Reading back the VTK XML files this crate writes ([`super::vtk`] `.vtp` sphere frames,
//! [`crate::fluid::vti`] `.vti` water frames, `.pvd` collections) for `cdema plot`. Only the
//! layout the writers use is understood: inline binary arrays (base64 of a UInt64 byte count and
//! the little-endian values). A file still being written (no closing `</VTKFile>`) reads as
//! `None`, so a plot taken during a run uses the complete frames only.

use std::path::{Path, PathBuf};

use super::base64;

/// The value of attribute `name` in the tag text `tag` (`<Tag a="1" b="2">`).
fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let at = tag.find(&key)? + key.len();
    let end = tag[at..].find('"')?;
    Some(&tag[at..at + end])
}

/// The first tag `<name ...>` of `xml`, its text without the brackets.
fn tag<'a>(xml: &'a str, name: &str) -> Option<&'a str> {
    let open = format!("<{name} ");
    let at = xml.find(&open)?;
    let end = xml[at..].find('>')?;
    Some(&xml[at..at + end])
}

/// Is `xml` a whole VTK file (the writer got to its closing tag)?
pub fn complete(xml: &str) -> bool {
    xml.trim_end().ends_with("</VTKFile>")
}

/// The values of the `DataArray` named `name`, as f64 (Float32, Float64, UInt32, UInt64, Int64).
pub fn array(xml: &str, name: &str) -> Option<Vec<f64>> {
    let key = format!("Name=\"{name}\"");
    let mut from = 0;
    while let Some(k) = xml[from..].find(&key) {
        let at = from + k;
        from = at + key.len();
        let start = xml[..at].rfind('<')?;
        let head = &xml[start..at];
        if !head.starts_with("<DataArray") {
            continue;
        }
        let close = at + xml[at..].find('>')?;
        let ty = attr(&xml[start..close], "type")?;
        let body_end = close + xml[close..].find("</DataArray>")?;
        let bytes = base64::decode(&xml[close + 1..body_end])?;
        let data = bytes.get(8..)?;
        let n = u64::from_le_bytes(bytes.get(..8)?.try_into().ok()?) as usize;
        if n > data.len() {
            return None;
        }
        let data = &data[..n];
        let conv: Vec<f64> = match ty {
            "Float32" => data.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap()) as f64).collect(),
            "Float64" => data.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect(),
            "UInt32" => data.chunks_exact(4).map(|c| u32::from_le_bytes(c.try_into().unwrap()) as f64).collect(),
            "UInt64" => data.chunks_exact(8).map(|c| u64::from_le_bytes(c.try_into().unwrap()) as f64).collect(),
            "Int64" => data.chunks_exact(8).map(|c| i64::from_le_bytes(c.try_into().unwrap()) as f64).collect(),
            _ => return None,
        };
        return Some(conv);
    }
    None
}

/// The spheres of one `.vtp` frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SphereFrame {
    /// s.
    pub time: f64,
    /// Centres, m.
    pub centre: Vec<[f64; 3]>,
    /// m.
    pub radius: Vec<f64>,
    pub material: Vec<u32>,
    /// 1 while the body is in the scene.
    pub active: Vec<u32>,
    /// γ_f per sphere (frames of scenes with concrete).
    pub gamma: Option<Vec<f64>>,
    /// The concrete's material index (frames of scenes with concrete).
    pub concrete_material: Option<u32>,
}

/// Parse a `.vtp` frame; `None` when it is incomplete or lacks points or radii.
pub fn sphere_frame(xml: &str) -> Option<SphereFrame> {
    if !complete(xml) {
        return None;
    }
    let p = array(xml, "Points")?;
    let radius = array(xml, "radius")?;
    let n = radius.len();
    if p.len() != 3 * n {
        return None;
    }
    let ints = |name: &str, default: u32| -> Vec<u32> {
        array(xml, name).filter(|v| v.len() == n).map_or(vec![default; n], |v| v.iter().map(|&x| x as u32).collect())
    };
    Some(SphereFrame {
        time: array(xml, "TimeValue").and_then(|v| v.first().copied()).unwrap_or(0.0),
        centre: p.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        radius,
        material: ints("material", 0),
        active: ints("active", 1),
        gamma: array(xml, "fracture_ratio").filter(|v| v.len() == n),
        concrete_material: array(xml, "concrete_material").and_then(|v| v.first().map(|&m| m as u32)),
    })
}

/// The water of one `.vti` frame: φ and α_s per cell, x fastest.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WaterFrame {
    pub time: f64,
    pub n: [usize; 3],
    /// Cell edge, m.
    pub h: f64,
    /// Lower corner, m.
    pub origin: [f64; 3],
    pub phi: Vec<f64>,
    pub solid: Vec<f64>,
}

/// Parse a `.vti` frame; `None` when it is incomplete or its arrays do not fit its extent.
pub fn water_frame(xml: &str) -> Option<WaterFrame> {
    if !complete(xml) {
        return None;
    }
    let img = tag(xml, "ImageData")?;
    let ext: Vec<usize> = attr(img, "WholeExtent")?.split_whitespace().filter_map(|v| v.parse().ok()).collect();
    let origin: Vec<f64> = attr(img, "Origin")?.split_whitespace().filter_map(|v| v.parse().ok()).collect();
    let h: f64 = attr(img, "Spacing")?.split_whitespace().next()?.parse().ok()?;
    if ext.len() != 6 || origin.len() != 3 {
        return None;
    }
    let n = [ext[1] - ext[0], ext[3] - ext[2], ext[5] - ext[4]];
    let cells = n[0] * n[1] * n[2];
    let phi = array(xml, "phi").filter(|v| v.len() == cells)?;
    let solid = array(xml, "solid").filter(|v| v.len() == cells).unwrap_or_else(|| vec![0.0; cells]);
    Some(WaterFrame {
        time: array(xml, "TimeValue").and_then(|v| v.first().copied()).unwrap_or(0.0),
        n,
        h,
        origin: [origin[0], origin[1], origin[2]],
        phi,
        solid,
    })
}

/// `(time, file)` of every `<DataSet>` of a `.pvd` collection, files resolved against the
/// collection's folder, in the file's order. `None` when `path` cannot be read or is incomplete.
pub fn pvd_entries(path: &Path) -> Option<Vec<(f64, PathBuf)>> {
    let text = std::fs::read_to_string(path).ok()?;
    if !complete(&text) {
        return None;
    }
    let base = path.parent().unwrap_or(Path::new("."));
    let mut out = Vec::new();
    let mut rest = text.as_str();
    while let Some(at) = rest.find("<DataSet ") {
        let end = rest[at..].find('>')? + at;
        let t = &rest[at..end];
        if let (Some(ts), Some(f)) = (attr(t, "timestep"), attr(t, "file")) {
            let f = f.replace("&amp;", "&").replace("&quot;", "\"").replace("&apos;", "'");
            out.push((ts.parse().ok()?, base.join(f.replace("&lt;", "<").replace("&gt;", ">"))));
        }
        rest = &rest[end..];
    }
    Some(out)
}
