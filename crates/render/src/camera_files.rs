//! Cameras from the calibration files users already have: ROS `camera_info` YAML, OpenCV FileStorage YAML and
//! XML, and kinseg's own TOML (see [`crate::camera`]).
//!
//! # Formats (structure confirmed from files written by the tools)
//! - **ROS `camera_info` YAML** (`camera_calibration` / `camera_calibration_parsers`): `image_width`,
//!   `image_height`, `camera_name`, `camera_matrix {rows: 3, cols: 3, data: [9]}`, `distortion_model`,
//!   `distortion_coefficients {rows: 1, cols: N, data}`, `rectification_matrix` (3×3), `projection_matrix`
//!   (3×4). Some writers give a matrix as a plain list, or prefix the file with `%YAML:1.0` and tag the matrices
//!   `!!opencv-matrix`: all are read.
//! - **OpenCV FileStorage YAML**: a first line `%YAML:1.0` (not a valid YAML 1.2 directive: it is blanked before
//!   parsing, keeping line numbers), matrices tagged `!!opencv-matrix` with `rows`, `cols`, `dt`, `data`. The
//!   calibration sample (`calibrateCamera`) writes `image_width`, `image_height`, `camera_matrix`,
//!   `distortion_coefficients` (1×5 or 5×1); OpenCV's `stereo_calib` sample writes `M1 D1 M2 D2` to
//!   `intrinsics.yml` and `R T R1 R2 P1 P2 Q` to `extrinsics.yml`; `K`/`D` are also read.
//! - **OpenCV FileStorage XML**: `<opencv_storage>` with one element per key; matrices carry
//!   `type_id="opencv-matrix"` and `<rows> <cols> <dt> <data>` children (data separated by white space).
//!
//! Keys: intrinsics from `camera_matrix`, `K` or `M1` (left) / `M2` (right); distortion from
//! `distortion_coefficients`, `D` or `D1` / `D2`. The image size must be given (`image_width`, `image_height`):
//! files without it (`stereo_calib`'s) are refused with a message saying which keys to add.
//!
//! # Distortion
//! kinseg's lens model is OpenCV's Brown–Conrady `k1 k2 p1 p2 k3` ([`Distortion`]). Supported: `plumb_bob` (4 or
//! 5 coefficients), `rational_polynomial` (8) and OpenCV's 4/5/8/12/14-coefficient vectors **when every
//! coefficient beyond `k3` is zero**; a non-zero `k4 k5 k6 s1…s4 τx τy` is refused, never dropped. `equidistant`
//! (fisheye) and any other model are refused. An empty coefficient list is the ideal pinhole.
//! The camera matrix must have zero skew (kinseg's camera has none) and last row `0 0 1`.
//!
//! # Stereo
//! kinseg's stereo model ([`Camera::baseline_m`]): the right camera sits `baseline_m` along the left camera's
//! +x, looking the same way. The view chosen when reading ([`StereoView`], left by default) picks whose
//! intrinsics the returned camera holds; the baseline is the same for both.
//! - **ROS pair** (two `camera_info` files, left then right): ROS's `projection_matrix` of the right camera has
//!   `P[0][3] = Tx = −fx'·B` (`sensor_msgs/CameraInfo`), so `baseline_m = −P[0][3] / P[0][0]` of the right file;
//!   the left file must have `P[0][3] = 0` (else the files are swapped).
//! - **OpenCV `stereoCalibrate`**: `T` maps left-camera points into the right camera (`p₂ = R·p₁ + T`), so a
//!   right camera on the left one's +x has `T ≈ (−B, 0, 0)`: `baseline_m = |T|`, and `T.x < 0` is required.
//!   `R` is not used: the right view assumes a rectified pair (parallel axes).
//!
//! Units: OpenCV's `T` is in the unit of the calibration target's square size, ROS's `Tx` in that of
//! `camera_calibration --square`. kinseg **requires metres**: a baseline over [`MAX_BASELINE_M`] (endoscope
//! baselines are millimetres) is refused as "looks like millimetres", never rescaled.
//!
//! Intrinsics are those of the **raw** (distorted) image: `camera_matrix` and `distortion_coefficients`, not the
//! rectified `projection_matrix`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use quick_xml::events::Event;
use yaml_rust2::{Yaml, YamlLoader};

use crate::camera::{Camera, Distortion, StereoView, MAX_SIDE_PX};
use crate::error::{RenderError, Result};

/// Longest accepted stereo baseline (m): a larger value is taken for millimetres and refused.
pub const MAX_BASELINE_M: f64 = 1.0;

/// How a camera file is read: chosen by [`camera_format`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CameraFormat {
    /// kinseg's TOML (see [`crate::camera`]).
    Toml,
    /// ROS `camera_info` or OpenCV FileStorage YAML.
    Yaml,
    /// OpenCV FileStorage XML.
    Xml,
}

/// The format of a camera file: by extension (`.toml`, `.yaml`/`.yml`, `.xml`), else by content (`<` first →
/// XML; a `%YAML` line, or a first setting written `key: value` rather than `key = value` → YAML; else TOML).
pub fn camera_format(path: &Path, text: &str) -> CameraFormat {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("toml") => return CameraFormat::Toml,
        Some("yaml" | "yml") => return CameraFormat::Yaml,
        Some("xml") => return CameraFormat::Xml,
        _ => {}
    }
    let body = text.trim_start_matches('\u{feff}').trim_start();
    if body.starts_with('<') {
        return CameraFormat::Xml;
    }
    for line in body.lines() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        if line.starts_with("%YAML") || line == "---" {
            return CameraFormat::Yaml;
        }
        return match (line.find(':'), line.find('=')) {
            (Some(c), Some(e)) if c < e => CameraFormat::Yaml,
            (Some(_), None) => CameraFormat::Yaml,
            _ => CameraFormat::Toml,
        };
    }
    CameraFormat::Toml
}

/// Reads a camera from one file (`view` picks a stereo file's camera), any supported format.
pub fn camera_from_file(path: &Path, view: StereoView) -> Result<Camera> {
    camera_from_files(&[path], view)
}

/// Reads a camera from one file, or from two: a ROS `camera_info` pair (left, then right) or OpenCV's
/// `intrinsics.yml` + `extrinsics.yml` (their keys are merged; a key in both is refused). `view` picks whose
/// intrinsics the camera holds (see the module docs).
pub fn camera_from_files<P: AsRef<Path>>(paths: &[P], view: StereoView) -> Result<Camera> {
    let mut files = Vec::with_capacity(paths.len());
    for p in paths {
        let path = p.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| RenderError::io(path, e))?;
        files.push((path.to_path_buf(), text));
    }
    match files.as_slice() {
        [(path, text)] => camera_from_text(path, text, view),
        [first, second] => {
            let a = storage_of(&first.0, &first.1)?;
            let b = storage_of(&second.0, &second.1)?;
            let source = format!("{} + {}", first.0.display(), second.0.display());
            let camera = if a.entries.contains_key("projection_matrix")
                && b.entries.contains_key("projection_matrix")
            {
                ros_pair(&a, &b, view)?
            } else {
                let mut merged = a;
                for (k, v) in b.entries {
                    if merged.entries.contains_key(&k) {
                        return Err(RenderError::parse(
                            &source,
                            format!("key `{k}` is in both files: expected a camera_info pair (left, right, each with a projection_matrix) or OpenCV intrinsics + extrinsics files"),
                        ));
                    }
                    merged.entries.insert(k, v);
                }
                merged.source = source.clone();
                merged.camera(view)?
            };
            camera.validate(&source)?;
            Ok(camera)
        }
        other => Err(RenderError::Option {
            option: "camera",
            value: format!("{} files", other.len()),
            expected:
                "one camera file, or two (ROS camera_info left,right; OpenCV intrinsics,extrinsics)",
        }),
    }
}

/// Parses a camera from the text of one file of any supported format; `source` names it in errors and its
/// extension (if any) chooses the format ([`camera_format`]).
pub fn camera_from_str(text: &str, source: &str, view: StereoView) -> Result<Camera> {
    camera_from_text(Path::new(source), text, view)
}

fn camera_from_text(path: &Path, text: &str, view: StereoView) -> Result<Camera> {
    let source = path.display().to_string();
    if camera_format(path, text) == CameraFormat::Toml {
        return Camera::from_toml_str(text, &source);
    }
    let storage = storage_of(path, text)?;
    let camera = storage.camera(view)?;
    camera.validate(&source)?;
    Ok(camera)
}

fn storage_of(path: &Path, text: &str) -> Result<Storage> {
    let source = path.display().to_string();
    match camera_format(path, text) {
        CameraFormat::Yaml => Storage::parse_yaml(text, &source),
        CameraFormat::Xml => Storage::parse_xml(text, &source),
        CameraFormat::Toml => Err(RenderError::parse(
            source,
            "a kinseg TOML camera cannot be combined with a second file: give it alone",
        )),
    }
}

/// One top-level value of a calibration file.
#[derive(Debug, Clone, PartialEq)]
enum Value {
    /// One number or a flat list of numbers.
    Numbers(Vec<f64>),
    /// A matrix, row-major.
    Matrix {
        rows: usize,
        cols: usize,
        data: Vec<f64>,
    },
    /// Text.
    Text(String),
    /// Anything else (nested maps, booleans, …): never used by a camera.
    Other,
}

impl Value {
    fn describe(&self) -> String {
        match self {
            Value::Numbers(v) if v.len() == 1 => format!("the number {}", v[0]),
            Value::Numbers(v) => format!("a list of {} numbers", v.len()),
            Value::Matrix { rows, cols, .. } => format!("a {rows}×{cols} matrix"),
            Value::Text(t) => format!("the text {t:?}"),
            Value::Other => "not a number, matrix or text".into(),
        }
    }
}

/// The top-level keys of a YAML or XML calibration file.
#[derive(Debug, Clone)]
struct Storage {
    source: String,
    entries: BTreeMap<String, Value>,
}

/// Offsets to `line:column` (1-based).
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let mut end = offset.min(text.len());
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let before = &text[..end];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

fn parse_number_list(text: &str) -> Option<Vec<f64>> {
    text.split_whitespace()
        .map(|t| t.parse::<f64>().ok())
        .collect()
}

fn yaml_number(y: &Yaml) -> Option<f64> {
    match y {
        Yaml::Integer(i) => Some(*i as f64),
        Yaml::Real(_) => y.as_f64(),
        _ => None,
    }
}

fn yaml_count(y: &Yaml) -> Option<usize> {
    match y {
        Yaml::Integer(i) => usize::try_from(*i).ok(),
        _ => None,
    }
}

/// A checked `rows × cols` matrix value: the data length must match.
fn matrix_value(rows: usize, cols: usize, data: Vec<f64>, ctx: &str) -> Result<Value> {
    if rows.checked_mul(cols) != Some(data.len()) {
        return Err(RenderError::parse(
            ctx,
            format!(
                "rows = {rows}, cols = {cols} but data holds {} values: expected rows × cols values",
                data.len()
            ),
        ));
    }
    Ok(Value::Matrix { rows, cols, data })
}

impl Storage {
    fn parse_yaml(text: &str, source: &str) -> Result<Self> {
        // OpenCV writes `%YAML:1.0`, which YAML parsers reject: blank the line, keep line numbers.
        let cleaned: String;
        let text = {
            let body = text.trim_start_matches('\u{feff}');
            if body.starts_with("%YAML:") {
                let end = body.find('\n').unwrap_or(body.len());
                cleaned = format!("{}{}", " ".repeat(end), &body[end..]);
                cleaned.as_str()
            } else {
                body
            }
        };
        let docs = YamlLoader::load_from_str(text).map_err(|e| {
            RenderError::parse(
                format!("{source}:{}:{}", e.marker().line(), e.marker().col() + 1),
                format!("invalid YAML: {}", e.info()),
            )
        })?;
        let Some(Yaml::Hash(map)) = docs.first() else {
            return Err(RenderError::parse(
                source,
                "expected a YAML mapping of calibration keys (image_width, camera_matrix, …)",
            ));
        };
        let mut entries = BTreeMap::new();
        for (k, v) in map {
            let key = match k {
                Yaml::String(s) => s.clone(),
                Yaml::Integer(i) => i.to_string(),
                _ => continue,
            };
            let ctx = format!("{source}: `{key}`");
            let value = Self::yaml_value(v, &ctx)?;
            entries.insert(key, value);
        }
        Ok(Self {
            source: source.to_string(),
            entries,
        })
    }

    fn yaml_value(v: &Yaml, ctx: &str) -> Result<Value> {
        Ok(match v {
            Yaml::Integer(_) | Yaml::Real(_) => match yaml_number(v) {
                Some(x) => Value::Numbers(vec![x]),
                None => Value::Other,
            },
            Yaml::String(s) => Value::Text(s.clone()),
            Yaml::Array(items) => {
                if let Some(flat) = items.iter().map(yaml_number).collect::<Option<Vec<_>>>() {
                    Value::Numbers(flat)
                } else if let Some(rows) = items
                    .iter()
                    .map(|r| match r {
                        Yaml::Array(cells) => cells.iter().map(yaml_number).collect(),
                        _ => None,
                    })
                    .collect::<Option<Vec<Vec<f64>>>>()
                {
                    let cols = rows.first().map_or(0, Vec::len);
                    if rows.iter().any(|r| r.len() != cols) {
                        return Err(RenderError::parse(
                            ctx,
                            "rows of different lengths: expected a matrix (equal-length rows of numbers)",
                        ));
                    }
                    let n = rows.len();
                    matrix_value(n, cols, rows.into_iter().flatten().collect(), ctx)?
                } else {
                    Value::Other
                }
            }
            Yaml::Hash(h) => {
                let get = |name: &str| h.get(&Yaml::String(name.to_string()));
                match (get("rows"), get("cols"), get("data")) {
                    (Some(r), Some(c), Some(d)) => {
                        let expected = "expected a matrix: `rows` and `cols` non-negative integers, `data` a list of numbers";
                        let rows = yaml_count(r).ok_or_else(|| {
                            RenderError::parse(ctx, format!("rows is {r:?}: {expected}"))
                        })?;
                        let cols = yaml_count(c).ok_or_else(|| {
                            RenderError::parse(ctx, format!("cols is {c:?}: {expected}"))
                        })?;
                        let data = match d {
                            Yaml::Array(items) => items.iter().map(yaml_number).collect(),
                            _ => None,
                        }
                        .ok_or_else(|| {
                            RenderError::parse(
                                ctx,
                                format!("data is not a list of numbers: {expected}"),
                            )
                        })?;
                        matrix_value(rows, cols, data, ctx)?
                    }
                    _ => Value::Other,
                }
            }
            _ => Value::Other,
        })
    }

    fn parse_xml(text: &str, source: &str) -> Result<Self> {
        let mut reader = quick_xml::Reader::from_str(text);
        let err_at = |pos: u64, message: String| {
            let (line, col) = line_col(text, usize::try_from(pos).unwrap_or(usize::MAX));
            RenderError::parse(format!("{source}:{line}:{col}"), message)
        };
        let mut entries = BTreeMap::new();
        // Depth 0: outside; 1: inside <opencv_storage>; 2: inside a key; 3: inside a matrix field.
        let mut depth = 0usize;
        let mut seen_root = false;
        let mut key = String::new();
        let mut is_matrix = false;
        let mut nested = false;
        let mut text_buf = String::new();
        let mut field = String::new();
        let mut fields: BTreeMap<String, String> = BTreeMap::new();
        loop {
            let event = reader
                .read_event()
                .map_err(|e| err_at(reader.error_position(), format!("invalid XML: {e}")))?;
            match event {
                Event::Start(e) => {
                    let name = e.name().as_ref().to_string();
                    match depth {
                        0 => {
                            if name != "opencv_storage" || seen_root {
                                return Err(err_at(
                                    reader.buffer_position(),
                                    format!("root element <{name}>: expected <opencv_storage> (an OpenCV FileStorage XML file)"),
                                ));
                            }
                            seen_root = true;
                        }
                        1 => {
                            key = name;
                            is_matrix = e
                                .try_get_attribute("type_id")
                                .ok()
                                .flatten()
                                .and_then(|a| {
                                    a.normalized_value(quick_xml::XmlVersion::Implicit1_0)
                                        .ok()
                                        .map(|v| v == "opencv-matrix")
                                })
                                .unwrap_or(false);
                            nested = false;
                            text_buf.clear();
                            fields.clear();
                        }
                        2 => {
                            nested = true;
                            field = name;
                            text_buf.clear();
                        }
                        _ => nested = true,
                    }
                    depth += 1;
                }
                Event::Empty(e) if depth == 1 => {
                    let name = e.name().as_ref().to_string();
                    entries.insert(name, Value::Text(String::new()));
                }
                Event::Text(t) if depth >= 2 => text_buf.push_str(&t.xml10_content()),
                Event::CData(t) if depth >= 2 => text_buf.push_str(&t.xml10_content()),
                Event::End(_) => {
                    match depth {
                        0 => {
                            return Err(err_at(
                                reader.buffer_position(),
                                "closing tag without an opening one".to_string(),
                            ))
                        }
                        3 => {
                            fields
                                .insert(std::mem::take(&mut field), std::mem::take(&mut text_buf));
                        }
                        2 => {
                            let ctx = format!("{source}: `{key}`");
                            let value = if is_matrix {
                                Self::xml_matrix(&fields, &ctx)?
                            } else if nested {
                                Value::Other
                            } else {
                                let t = text_buf.trim();
                                match parse_number_list(t) {
                                    Some(v) if !v.is_empty() => Value::Numbers(v),
                                    _ => Value::Text(t.to_string()),
                                }
                            };
                            entries.insert(std::mem::take(&mut key), value);
                            text_buf.clear();
                        }
                        _ => {}
                    }
                    depth -= 1;
                }
                Event::Eof => break,
                _ => {}
            }
        }
        if !seen_root {
            return Err(RenderError::parse(
                source,
                "no <opencv_storage> element: expected an OpenCV FileStorage XML file",
            ));
        }
        if depth != 0 {
            return Err(RenderError::parse(
                source,
                "the file ends inside an element (truncated XML)",
            ));
        }
        Ok(Self {
            source: source.to_string(),
            entries,
        })
    }

    fn xml_matrix(fields: &BTreeMap<String, String>, ctx: &str) -> Result<Value> {
        let expected = "expected an opencv-matrix with <rows>, <cols> (non-negative integers) and <data> (numbers)";
        let count = |name: &str| -> Result<usize> {
            let t = fields.get(name).map(|s| s.trim()).unwrap_or("");
            t.parse::<usize>()
                .map_err(|_| RenderError::parse(ctx, format!("<{name}> is {t:?}: {expected}")))
        };
        let rows = count("rows")?;
        let cols = count("cols")?;
        let data_text = fields.get("data").map(String::as_str).unwrap_or("");
        let data = parse_number_list(data_text).ok_or_else(|| {
            RenderError::parse(
                ctx,
                format!("<data> holds something other than numbers: {expected}"),
            )
        })?;
        matrix_value(rows, cols, data, ctx)
    }

    fn err(&self, key: &str, message: impl Into<String>) -> RenderError {
        RenderError::parse(format!("{}: `{key}`", self.source), message)
    }

    fn first_of<'a>(&'a self, keys: &[&'a str]) -> Option<(&'a str, &'a Value)> {
        keys.iter()
            .find_map(|k| self.entries.get(*k).map(|v| (*k, v)))
    }

    /// The matrix under `key` as (rows, cols, data); a flat list is one row.
    fn matrix<'a>(&self, key: &str, value: &'a Value) -> Result<(usize, usize, &'a [f64])> {
        match value {
            Value::Matrix { rows, cols, data } => Ok((*rows, *cols, data)),
            Value::Numbers(v) => Ok((1, v.len(), v)),
            other => Err(self.err(key, format!("is {}: expected a matrix", other.describe()))),
        }
    }

    fn size_px(&self, key: &str) -> Result<u32> {
        match self.entries.get(key) {
            Some(Value::Numbers(v)) if v.len() == 1 => {
                let x = v[0];
                if x.fract() == 0.0 && x >= 1.0 && x <= f64::from(MAX_SIDE_PX) {
                    Ok(x as u32)
                } else {
                    Err(self.err(key, format!("is {x}: expected a whole number of pixels, 1 … {MAX_SIDE_PX}")))
                }
            }
            Some(other) => Err(self.err(key, format!("is {}: expected a whole number of pixels", other.describe()))),
            None => Err(self.err(
                key,
                "missing: the image size in pixels is required (`image_width` and `image_height`); OpenCV's \
                 stereo_calib does not write it: add `image_width: W` and `image_height: H` to the file",
            )),
        }
    }

    /// fx, fy, cx, cy of a 3×3 camera matrix.
    fn intrinsics(&self, key: &str, value: &Value) -> Result<[f64; 4]> {
        let (rows, cols, k) = self.matrix(key, value)?;
        if !((rows == 3 && cols == 3) || (rows == 1 && cols == 9)) {
            return Err(self.err(
                key,
                format!("is {rows}×{cols}: expected the 3×3 camera matrix"),
            ));
        }
        let tol = 1e-9 * k[0].abs().max(1.0);
        if k[1].abs() > tol {
            return Err(self.err(
                key,
                format!(
                    "has skew K[0][1] = {}: expected 0 (kinseg's camera has no skew)",
                    k[1]
                ),
            ));
        }
        if k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || (k[8] - 1.0).abs() > 1e-12 {
            return Err(self.err(
                key,
                format!(
                    "has rows 2–3 = [{}, {}, {}], [{}, {}, {}]: expected [0, fy, cy], [0, 0, 1]",
                    k[3], k[4], k[5], k[6], k[7], k[8]
                ),
            ));
        }
        Ok([k[0], k[4], k[2], k[5]])
    }

    /// The distortion under `key` with model `model` (ROS `distortion_model`, absent in OpenCV files).
    fn distortion(
        &self,
        key: &str,
        value: &Value,
        model: Option<&str>,
    ) -> Result<Option<Distortion>> {
        let (rows, cols, c) = self.matrix(key, value)?;
        if rows > 1 && cols > 1 {
            return Err(self.err(
                key,
                format!("is {rows}×{cols}: expected a coefficient vector (1×N or N×1)"),
            ));
        }
        let n = c.len();
        let counts_ok = match model {
            None => matches!(n, 0 | 4 | 5 | 8 | 12 | 14),
            Some("plumb_bob") => matches!(n, 0 | 4 | 5),
            Some("rational_polynomial") => matches!(n, 0 | 8),
            Some(m @ ("equidistant" | "fisheye")) => {
                return Err(self.err(
                    "distortion_model",
                    format!(
                        "is {m:?} (fisheye): kinseg's lens model is Brown–Conrady (k1 k2 p1 p2 k3); supported models \
                         are plumb_bob and rational_polynomial with k4 = k5 = k6 = 0"
                    ),
                ))
            }
            Some(m) => {
                return Err(self.err(
                    "distortion_model",
                    format!("is {m:?}: supported models are plumb_bob and rational_polynomial (with k4 = k5 = k6 = 0)"),
                ))
            }
        };
        if !counts_ok {
            return Err(self.err(
                key,
                format!(
                    "holds {n} coefficients{}: expected {}",
                    model.map(|m| format!(" for model {m}")).unwrap_or_default(),
                    match model {
                        Some("plumb_bob") => "5 (k1 k2 p1 p2 k3) or 4",
                        Some("rational_polynomial") => "8 (k1 k2 p1 p2 k3 k4 k5 k6)",
                        _ => "OpenCV's 4, 5, 8, 12 or 14 (k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4 [τx τy]]]])",
                    }
                ),
            ));
        }
        const NAMES: [&str; 14] = [
            "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4", "τx", "τy",
        ];
        for (i, v) in c.iter().enumerate().skip(5) {
            if *v != 0.0 {
                return Err(self.err(
                    key,
                    format!(
                        "coefficient {} = {v} (index {i}) is not zero: kinseg's lens model has only k1 k2 p1 p2 k3 \
                         and refuses to drop a term",
                        NAMES.get(i).copied().unwrap_or("?")
                    ),
                ));
            }
        }
        if let Some(bad) = c.iter().find(|v| !v.is_finite()) {
            return Err(self.err(key, format!("holds {bad}: expected finite coefficients")));
        }
        let at = |i: usize| c.get(i).copied().unwrap_or(0.0);
        let d = Distortion {
            k1: at(0),
            k2: at(1),
            p1: at(2),
            p2: at(3),
            k3: at(4),
        };
        Ok((!d.is_zero()).then_some(d))
    }

    /// One camera's intrinsics, distortion and size: `keys` = (camera matrix keys, distortion keys).
    fn single(&self, k_keys: &[&str], d_keys: &[&str]) -> Result<Camera> {
        let (k_key, k_value) = self.first_of(k_keys).ok_or_else(|| {
            RenderError::parse(
                &self.source,
                format!(
                    "no camera matrix: expected one of the keys {}",
                    k_keys.join(", ")
                ),
            )
        })?;
        let [fx, fy, cx, cy] = self.intrinsics(k_key, k_value)?;
        let model = match self.entries.get("distortion_model") {
            Some(Value::Text(m)) => Some(m.as_str()),
            Some(other) => {
                return Err(self.err(
                    "distortion_model",
                    format!(
                        "is {}: expected a model name (plumb_bob, rational_polynomial)",
                        other.describe()
                    ),
                ))
            }
            None => None,
        };
        let distortion = match self.first_of(d_keys) {
            Some((d_key, d_value)) => self.distortion(d_key, d_value, model)?,
            None => None,
        };
        Ok(Camera {
            fx_px: fx,
            fy_px: fy,
            cx_px: cx,
            cy_px: cy,
            width_px: self.size_px("image_width")?,
            height_px: self.size_px("image_height")?,
            distortion,
            baseline_m: None,
        })
    }

    /// The camera of this file for `view` (OpenCV stereo files: `M1 D1` / `M2 D2`, baseline from `T`).
    fn camera(&self, view: StereoView) -> Result<Camera> {
        let mut camera = match view {
            StereoView::Left => self.single(
                &["camera_matrix", "K", "M1"],
                &["distortion_coefficients", "D", "D1"],
            )?,
            StereoView::Right => {
                if !self.entries.contains_key("M2") {
                    return Err(RenderError::parse(
                        &self.source,
                        "the right view needs the right camera: an OpenCV stereo file with M2, D2 and T, or a \
                         camera_info pair (left, right)",
                    ));
                }
                self.single(&["M2"], &["D2"])?
            }
        };
        if let Some(t) = self.entries.get("T") {
            camera.baseline_m = Some(self.baseline_from_t(t)?);
        } else if view == StereoView::Right {
            return Err(self.err(
                "T",
                "missing: the right view needs the stereo translation T (stereoCalibrate's)",
            ));
        }
        Ok(camera)
    }

    fn baseline_from_t(&self, t: &Value) -> Result<f64> {
        let (rows, cols, v) = self.matrix("T", t)?;
        if v.len() != 3 || (rows > 1 && cols > 1) {
            return Err(self.err(
                "T",
                format!("is {rows}×{cols}: expected the 3×1 stereo translation"),
            ));
        }
        let b = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if !(b.is_finite() && b > 0.0) {
            return Err(self.err(
                "T",
                format!("is {v:?}: expected a non-zero, finite translation"),
            ));
        }
        if v[0] >= 0.0 {
            return Err(self.err(
                "T",
                format!(
                    "is {v:?}: expected T.x < 0 (stereoCalibrate's p₂ = R·p₁ + T for a right camera on the left \
                     camera's +x); are the cameras swapped?"
                ),
            ));
        }
        check_baseline(b, &format!("{}: `T`", self.source))
    }
}

fn check_baseline(b: f64, ctx: &str) -> Result<f64> {
    if b > MAX_BASELINE_M {
        return Err(RenderError::parse(
            ctx,
            format!(
                "gives a stereo baseline of {b}: kinseg requires metres and a baseline over {MAX_BASELINE_M} m looks \
                 like millimetres (the calibration target's square size was given in mm): recalibrate or convert \
                 to metres"
            ),
        ));
    }
    Ok(b)
}

/// A ROS `camera_info` pair: left intrinsics (or right, for `view` right), baseline from the right P.
fn ros_pair(left: &Storage, right: &Storage, view: StereoView) -> Result<Camera> {
    let k = ["camera_matrix", "K"];
    let d = ["distortion_coefficients", "D"];
    let l = left.single(&k, &d)?;
    let r = right.single(&k, &d)?;
    if (l.width_px, l.height_px) != (r.width_px, r.height_px) {
        return Err(RenderError::parse(
            format!("{} + {}", left.source, right.source),
            format!(
                "image sizes differ ({}×{} and {}×{}): expected the two cameras of one stereo pair",
                l.width_px, l.height_px, r.width_px, r.height_px
            ),
        ));
    }
    let p_of = |s: &Storage| -> Result<[f64; 12]> {
        let value = s.entries.get("projection_matrix").ok_or_else(|| {
            s.err(
                "projection_matrix",
                "missing: a stereo pair needs both projection matrices",
            )
        })?;
        let (rows, cols, p) = s.matrix("projection_matrix", value)?;
        if p.len() != 12 || (rows > 1 && (rows, cols) != (3, 4)) {
            return Err(s.err(
                "projection_matrix",
                format!("is {rows}×{cols}: expected 3×4"),
            ));
        }
        let mut out = [0.0; 12];
        out.copy_from_slice(p);
        Ok(out)
    };
    let pl = p_of(left)?;
    let pr = p_of(right)?;
    if pl[3] != 0.0 {
        return Err(left.err(
            "projection_matrix",
            format!(
                "has P[0][3] = {} ≠ 0: this is the right camera of a pair (Tx = −fx'·B); give the left camera's file \
                 first",
                pl[3]
            ),
        ));
    }
    if !(pr[0].is_finite() && pr[0] > 0.0) {
        return Err(right.err(
            "projection_matrix",
            format!("has P[0][0] = {}: expected fx' > 0", pr[0]),
        ));
    }
    let b = -pr[3] / pr[0];
    if !(b.is_finite() && b > 0.0) {
        return Err(right.err(
            "projection_matrix",
            format!(
                "has P[0][3] = {}: expected Tx = −fx'·B < 0 for the right camera of a pair (sensor_msgs/CameraInfo)",
                pr[3]
            ),
        ));
    }
    let b = check_baseline(b, &format!("{}: `projection_matrix`", right.source))?;
    let chosen = match view {
        StereoView::Left => l,
        StereoView::Right => r,
    };
    Ok(Camera {
        baseline_m: Some(b),
        ..chosen
    })
}

/// The paths of a `--camera` argument: one file, or two separated by a comma (`left.yaml,right.yaml`).
pub fn split_camera_paths(arg: &Path) -> Vec<PathBuf> {
    if arg.exists() {
        return vec![arg.to_path_buf()];
    }
    match arg.to_str() {
        Some(s) if s.contains(',') => s.split(',').map(PathBuf::from).collect(),
        _ => vec![arg.to_path_buf()],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_by_extension_and_content() {
        let p = Path::new("cam");
        assert_eq!(
            camera_format(Path::new("a.toml"), "x: 1"),
            CameraFormat::Toml
        );
        assert_eq!(camera_format(Path::new("a.YML"), ""), CameraFormat::Yaml);
        assert_eq!(
            camera_format(p, "  <?xml version=\"1.0\"?>"),
            CameraFormat::Xml
        );
        assert_eq!(camera_format(p, "%YAML:1.0\n---\n"), CameraFormat::Yaml);
        assert_eq!(
            camera_format(p, "# c\nimage_width: 640\n"),
            CameraFormat::Yaml
        );
        assert_eq!(camera_format(p, "fx = 600.0\n"), CameraFormat::Toml);
        assert_eq!(camera_format(p, "name = \"a:b\"\n"), CameraFormat::Toml);
    }

    #[test]
    fn line_col_counts_from_one() {
        assert_eq!(line_col("ab\ncd", 4), (2, 2));
        assert_eq!(line_col("é", 1), (1, 1));
    }
}
