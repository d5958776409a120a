//! `gonio._gonio`: the Rust side of the Python package. Thin wrappers of the gonio crates on
//! flat `(n, 3)` float32 arrays; the Python side (`pysrc/gonio/__init__.py`) broadcasts shapes,
//! converts dtypes and documents the API. Every error becomes a `gonio.GonioError` carrying
//! gonio's message, and the GIL is released while the crates work.

use glam::DVec3;
use gonio_brdf::eval::{Dirs, SampleIn, SampleOut};
use gonio_brdf::io::Format;
use gonio_brdf::quadrature::resample::{resample, ResampleOptions};
use gonio_brdf::{PreparedBrdf, Source};
use gonio_render::exrio::{
    decode_exr, exr_bytes, exr_header, fingerprint, merge_parts, read_exr as read_exr_file,
    ShardInfo,
};
use gonio_render::render::{on_threads, render as render_world, RenderOptions, Shard, World};
use gonio_render::scene::{Integrator, Overrides, Scene};
use gonio_simd::Isa;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray2, ToPyArray,
};
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use std::path::{Path, PathBuf};
use std::sync::Arc;

create_exception!(
    gonio,
    GonioError,
    PyException,
    "An error reported by gonio."
);

/// Any error as a `GonioError` with its message.
fn err(e: impl std::fmt::Display) -> PyErr {
    GonioError::new_err(e.to_string())
}

/// How a `Brdf` evaluates: the f64 scalar reference, or the SIMD kernels at a level.
#[derive(Debug, Clone, Copy)]
enum Evaluator {
    Reference,
    Simd(Isa),
}

impl Evaluator {
    /// `simd=` (None: $GONIO_SIMD, else the widest level): a level name, `auto` or
    /// `reference`.
    fn parse(simd: Option<&str>) -> PyResult<Evaluator> {
        match simd {
            Some("reference") => Ok(Evaluator::Reference),
            Some(s) => Isa::parse(s).map(Evaluator::Simd).map_err(err),
            None => Isa::from_env().map(Evaluator::Simd).map_err(err),
        }
    }

    fn name(self) -> &'static str {
        match self {
            Evaluator::Reference => "reference",
            Evaluator::Simd(isa) => isa.name(),
        }
    }

    /// The SIMD level for the batch calls (the reference evaluates on the scalar backend
    /// where gonio has no separate reference: pdf and sample).
    fn isa(self) -> Isa {
        match self {
            Evaluator::Reference => Isa::scalar(),
            Evaluator::Simd(isa) => isa,
        }
    }
}

/// A loaded BRDF: what `gonio eval` and `gonio sample` evaluate.
#[pyclass(module = "gonio._gonio", frozen)]
struct Brdf {
    prepared: PreparedBrdf,
    format: Format,
    /// The file's bytes, for pickling (the object rebuilds from them anywhere).
    bytes: Arc<Vec<u8>>,
    eval: Evaluator,
    name: String,
    kind: &'static str,
}

/// `(n, 3)` float32 rows as three columns, each row checked finite (the error names the
/// argument and row).
fn columns(a: &PyReadonlyArray2<'_, f32>, what: &str) -> PyResult<[Vec<f32>; 3]> {
    let v = a.as_array();
    if v.ncols() != 3 {
        return Err(err(format!(
            "{what}: {} components per vector, expected 3",
            v.ncols()
        )));
    }
    let n = v.nrows();
    let mut c = [
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    ];
    let mut push = |i: usize, r: [f32; 3]| {
        if !r.iter().all(|x| x.is_finite()) {
            return Err(err(format!("{what}[{i}] = {r:?}: not finite")));
        }
        for k in 0..3 {
            c[k].push(r[k]);
        }
        Ok(())
    };
    // The Python side passes C-contiguous arrays: one pass over the memory.
    match a.as_slice() {
        Ok(flat) => {
            for (i, r) in flat.chunks_exact(3).enumerate() {
                push(i, [r[0], r[1], r[2]])?;
            }
        }
        Err(_) => {
            for (i, r) in v.rows().into_iter().enumerate() {
                push(i, [r[0], r[1], r[2]])?;
            }
        }
    }
    Ok(c)
}

/// Channel-major values (`c` blocks of `n`) as a row-major `(n, c)` array.
fn row_major<'py>(
    py: Python<'py>,
    f: &[f32],
    n: usize,
    c: usize,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let mut v = vec![0f32; n * c];
    for k in 0..c {
        for (i, x) in f[k * n..(k + 1) * n].iter().enumerate() {
            v[i * c + k] = *x;
        }
    }
    v.into_pyarray(py).reshape([n, c]).map_err(err)
}

impl Brdf {
    fn new(
        format: Format,
        bytes: Arc<Vec<u8>>,
        source: Source,
        eval: Evaluator,
        name: String,
    ) -> PyResult<Brdf> {
        let kind = source.kind();
        let prepared = PreparedBrdf::new(source).map_err(err)?;
        Ok(Brdf {
            kind,
            prepared,
            format,
            bytes,
            eval,
            name,
        })
    }
}

/// The columns of a pair of `(n, 3)` arrays, both checked, and n.
type Pairs = ([Vec<f32>; 3], [Vec<f32>; 3], usize);
fn pair_columns(wi: &PyReadonlyArray2<'_, f32>, wo: &PyReadonlyArray2<'_, f32>) -> PyResult<Pairs> {
    let (wi, wo) = (columns(wi, "wi")?, columns(wo, "wo")?);
    let n = wi[0].len();
    if wo[0].len() != n {
        return Err(err(format!("wi has {n} vectors, wo {}", wo[0].len())));
    }
    Ok((wi, wo, n))
}

/// The pairs as the batch calls take them.
fn dirs<'a>(wi: &'a [Vec<f32>; 3], wo: &'a [Vec<f32>; 3]) -> PyResult<Dirs<'a>> {
    Dirs::new([&wi[0], &wi[1], &wi[2]], [&wo[0], &wo[1], &wo[2]]).map_err(err)
}

#[pymethods]
impl Brdf {
    /// f (1/sr) at `n` pairs: wi, wo of shape (n, 3), local frame, z = normal; (n, C).
    fn eval<'py>(
        &self,
        py: Python<'py>,
        wi: PyReadonlyArray2<'py, f32>,
        wo: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let (wi, wo, n) = pair_columns(&wi, &wo)?;
        let c = self.prepared.channel_count();
        let f = py.detach(|| -> PyResult<Vec<f32>> {
            let mut f = vec![0f32; n * c];
            match self.eval {
                Evaluator::Reference => {
                    let mut one = vec![0f32; c];
                    for i in 0..n {
                        let d = |v: &[Vec<f32>; 3]| {
                            DVec3::new(v[0][i] as f64, v[1][i] as f64, v[2][i] as f64)
                        };
                        self.prepared.eval_reference(d(&wi), d(&wo), &mut one);
                        for k in 0..c {
                            f[k * n + i] = one[k];
                        }
                    }
                }
                Evaluator::Simd(isa) => {
                    self.prepared
                        .eval_batch(isa, dirs(&wi, &wo)?, None, &mut f)
                        .map_err(err)?;
                }
            }
            Ok(f)
        })?;
        row_major(py, &f, n, c)
    }

    /// Seconds of each of `repeats` evaluations of the pairs by the Rust batch call alone
    /// (the columns made once, no conversion): what `bench/python-eval.py` compares `eval`
    /// with.
    fn _time_eval_batch(
        &self,
        py: Python<'_>,
        wi: PyReadonlyArray2<'_, f32>,
        wo: PyReadonlyArray2<'_, f32>,
        repeats: usize,
    ) -> PyResult<Vec<f64>> {
        let (wi, wo, n) = pair_columns(&wi, &wo)?;
        let mut f = vec![0f32; n * self.prepared.channel_count()];
        let isa = self.eval.isa();
        py.detach(|| {
            (0..repeats)
                .map(|_| {
                    let t = std::time::Instant::now();
                    self.prepared
                        .eval_batch(isa, dirs(&wi, &wo)?, None, &mut f)
                        .map_err(err)?;
                    Ok(t.elapsed().as_secs_f64())
                })
                .collect()
        })
    }

    /// Density per unit solid angle with which `sample` draws each wo given its wi; (n,).
    /// With `from_viewer`, the density with which it draws each wi given its wo.
    #[pyo3(signature = (wi, wo, from_viewer = false))]
    fn pdf<'py>(
        &self,
        py: Python<'py>,
        wi: PyReadonlyArray2<'py, f32>,
        wo: PyReadonlyArray2<'py, f32>,
        from_viewer: bool,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let (wi, wo, n) = pair_columns(&wi, &wo)?;
        let p = py.detach(|| -> PyResult<Vec<f32>> {
            let mut p = vec![0f32; n];
            let (isa, d) = (self.eval.isa(), dirs(&wi, &wo)?);
            if from_viewer {
                self.prepared.pdf_wi_batch(isa, d, None, &mut p)
            } else {
                self.prepared.pdf_batch(isa, d, None, &mut p)
            }
            .map_err(err)?;
            Ok(p)
        })?;
        Ok(p.into_pyarray(py))
    }

    /// One wo per wi with the uniform numbers u (n, 2): (wo (n, 3), weight (n, C), pdf (n,)).
    /// With `from_viewer`, the given directions are wo and the drawn ones wi (the light side,
    /// in the measurement's own orientation).
    #[allow(clippy::type_complexity)]
    #[pyo3(signature = (wi, u, from_viewer = false))]
    fn sample<'py>(
        &self,
        py: Python<'py>,
        wi: PyReadonlyArray2<'py, f32>,
        u: PyReadonlyArray2<'py, f32>,
        from_viewer: bool,
    ) -> PyResult<(
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<f32>>,
    )> {
        let wi = columns(&wi, if from_viewer { "wo" } else { "wi" })?;
        let uv = u.as_array();
        let n = wi[0].len();
        if uv.ncols() != 2 || uv.nrows() != n {
            return Err(err(format!(
                "u: shape ({}, {}), expected ({n}, 2)",
                uv.nrows(),
                uv.ncols()
            )));
        }
        let mut uc = [Vec::with_capacity(n), Vec::with_capacity(n)];
        for (i, r) in uv.rows().into_iter().enumerate() {
            if !r.iter().all(|x| x.is_finite()) {
                return Err(err(format!("u[{i}] = {r}: not finite")));
            }
            uc[0].push(r[0]);
            uc[1].push(r[1]);
        }
        let c = self.prepared.channel_count();
        let (wo, weight, pdf) = py.detach(|| -> PyResult<_> {
            let [mut x, mut y, mut z] = [vec![0f32; n], vec![0f32; n], vec![0f32; n]];
            let (mut pdf, mut weight) = (vec![0f32; n], vec![0f32; n * c]);
            let input = SampleIn::new([&wi[0], &wi[1], &wi[2]], [&uc[0], &uc[1]]).map_err(err)?;
            let out = SampleOut {
                wo: [&mut x, &mut y, &mut z],
                pdf: &mut pdf,
                weight: &mut weight,
            };
            if from_viewer {
                self.prepared
                    .sample_wi_batch(self.eval.isa(), input, None, out)
            } else {
                self.prepared
                    .sample_batch(self.eval.isa(), input, None, out)
            }
            .map_err(err)?;
            x.extend_from_slice(&y);
            x.extend_from_slice(&z);
            Ok((x, weight, pdf))
        })?;
        Ok((
            row_major(py, &wo, n, 3)?,
            row_major(py, &weight, n, c)?,
            pdf.into_pyarray(py),
        ))
    }

    /// Directional albedo per channel at each incidence wi (n, 3): (n, C).
    fn albedo<'py>(
        &self,
        py: Python<'py>,
        wi: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let wi = columns(&wi, "wi")?;
        let n = wi[0].len();
        let c = self.prepared.channel_count();
        let a = py.detach(|| -> PyResult<Vec<Vec<f32>>> {
            (0..n)
                .map(|i| {
                    let d = DVec3::new(wi[0][i] as f64, wi[1][i] as f64, wi[2][i] as f64);
                    let d = d
                        .try_normalize()
                        .ok_or_else(|| err(format!("wi[{i}]: zero length")))?;
                    let (sigma, psi) = (d.z.clamp(-1.0, 1.0).acos(), d.y.atan2(d.x));
                    let a = gonio_brdf::quadrature::albedo::albedo_batch(
                        &self.prepared,
                        self.eval.isa(),
                        sigma,
                        psi,
                    )
                    .map_err(err)?;
                    Ok(a.into_iter().map(|x| x as f32).collect())
                })
                .collect()
        })?;
        let flat: Vec<f32> = a.into_iter().flatten().collect();
        flat.into_pyarray(py).reshape([n, c]).map_err(err)
    }

    /// What `gonio inspect` says first: format, kind, channels, axes.
    #[getter]
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("file", &self.name)?;
        d.set_item("format", self.format.name())?;
        d.set_item("kind", self.kind)?;
        let ch = self.prepared.channels();
        d.set_item("channels", ch.names())?;
        d.set_item("channel_kind", ch.label())?;
        if let gonio_brdf::Channels::Spectral(w) = ch {
            d.set_item("wavelengths", w.clone())?;
        }
        d.set_item("isotropic", self.prepared.is_isotropic())?;
        d.set_item("simd", self.eval.name())?;
        if let gonio_brdf::eval::SourceRef::Table(t) = self.prepared.source() {
            let axes = PyDict::new(py);
            for (name, a) in ["psi", "sigma", "phi", "theta"].iter().zip(t.axes()) {
                let deg: Vec<f64> = a.knots().iter().map(|k| (*k as f64).to_degrees()).collect();
                axes.set_item(name, deg)?;
            }
            d.set_item("axes_deg", axes)?;
        }
        Ok(d)
    }

    /// Write a table (a gonio table or Zemax file, as loaded) to `path` in the format its
    /// extension names (.gonio, .bsdf Zemax, .binary MERL), as `gonio convert` does; RGL and
    /// MERL measurements are not tables (`gonio convert --resample` makes one).
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let gonio_brdf::eval::SourceRef::Table(t) = self.prepared.source() else {
            return Err(err(format!(
                "{}: a {} is not a table; make one with `gonio convert IN OUT.gonio --resample`",
                self.name, self.kind
            )));
        };
        let format = Format::for_output(&path).ok_or_else(|| {
            err(format!(
                "{}: cannot tell the format from the extension; name it .gonio, .bsdf or .binary",
                path.display()
            ))
        })?;
        py.detach(|| gonio_brdf::save(&path, format, t))
            .map_err(err)
    }

    /// `gonio convert IN OUT.gonio --resample`: a specular table of this source on knots
    /// refined to the targets, and its report (errors on random pairs, knots, whether the
    /// target was met). `max_knots` is (θ, σ, φ, ψ) as the CLI's `--max-knots`.
    #[pyo3(signature = (max_error=None, max_albedo_error=None, max_knots=None))]
    fn resample<'py>(
        &self,
        py: Python<'py>,
        max_error: Option<f64>,
        max_albedo_error: Option<f64>,
        max_knots: Option<[usize; 4]>,
    ) -> PyResult<(Brdf, Bound<'py, PyDict>)> {
        let d = ResampleOptions::default();
        let opts = ResampleOptions {
            max_error: max_error.unwrap_or(d.max_error),
            max_albedo_error: max_albedo_error.unwrap_or(d.max_albedo_error),
            max_knots: max_knots.map_or(d.max_knots, |[t, s, p, q]| [q, s, p, t]),
            ..d
        };
        let (table, rep) = py
            .detach(|| resample(self.prepared.brdf(), &opts, &mut |_| {}))
            .map_err(|e| err(format!("{}: {e}", self.name)))?;
        let bytes = gonio_brdf::io::native::write(&table);
        let eval = self.eval;
        let name = format!("{} (resampled)", self.name);
        let b = Brdf::new(
            Format::Native,
            Arc::new(bytes),
            Source::Table(table),
            eval,
            name,
        )?;
        let r = PyDict::new(py);
        let [q, s, p, t] = rep.knots;
        r.set_item("knots", (t, s, p, q))?;
        r.set_item("rel_l2", rep.error.rel_l2)?;
        r.set_item("rel_l2_85", rep.error.rel_l2_85)?;
        r.set_item("median_rel", rep.error.median_rel)?;
        r.set_item("pairs", rep.error.pairs)?;
        r.set_item("target_met", rep.target_met)?;
        Ok((b, r))
    }

    /// Number of channels.
    #[getter]
    fn channels(&self) -> usize {
        self.prepared.channel_count()
    }

    #[allow(clippy::type_complexity)]
    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(
        Bound<'py, PyAny>,
        (usize, Bound<'py, PyBytes>, String, String),
    )> {
        let f = py.import("gonio._gonio")?.getattr("_from_bytes")?;
        let index = Format::ALL
            .iter()
            .position(|&x| x == self.format)
            .unwrap_or(0);
        let simd = self.eval.name().to_string();
        Ok((
            f,
            (
                index,
                PyBytes::new(py, &self.bytes),
                self.name.clone(),
                simd,
            ),
        ))
    }

    fn __repr__(&self) -> String {
        format!(
            "gonio.Brdf({:?}: {}, {} channel(s), simd {})",
            self.name,
            self.format.name(),
            self.prepared.channel_count(),
            self.eval.name()
        )
    }
}

/// Load any file gonio reads (by content).
#[pyfunction]
#[pyo3(signature = (path, simd=None))]
fn load(py: Python<'_>, path: PathBuf, simd: Option<&str>) -> PyResult<Brdf> {
    let eval = Evaluator::parse(simd)?;
    let (format, bytes, source) = py
        .detach(|| gonio_brdf::io::load_with_bytes(&path))
        .map_err(err)?;
    Brdf::new(
        format,
        Arc::new(bytes),
        source,
        eval,
        path.display().to_string(),
    )
}

/// Rebuild a pickled `Brdf`.
#[pyfunction]
fn _from_bytes(format: usize, bytes: Vec<u8>, name: String, simd: String) -> PyResult<Brdf> {
    let f = *Format::ALL
        .get(format)
        .ok_or_else(|| err(format!("format index {format}")))?;
    let eval = Evaluator::parse(Some(&simd))?;
    let source = gonio_brdf::io::parse(f, &bytes).map_err(|e| err(format!("{name}: {e}")))?;
    Brdf::new(f, Arc::new(bytes), source, eval, name)
}

/// Render the scene file at `path`, or the scene given as `json` (a dict in the TOML schema;
/// its relative paths are relative to the working directory), with the CLI's overrides.
/// `mode` "image": (height, width, 3) float32 linear RGB of the rendered crop; "exr": the
/// bytes of the EXR `gonio render -o part.exr` writes (pixels and shard record); "info": the
/// settings after the overrides (width, height, samples per pixel taken), without rendering.
#[pyfunction]
#[pyo3(signature = (path=None, json=None, mode="image", width=None, height=None, spp=None, integrator=None, max_depth=None, seed=None, threads=0, simd=None, tile=None, crop=None, spp_range=None))]
#[allow(clippy::too_many_arguments)]
fn render<'py>(
    py: Python<'py>,
    path: Option<PathBuf>,
    json: Option<&str>,
    mode: &str,
    width: Option<u32>,
    height: Option<u32>,
    spp: Option<u32>,
    integrator: Option<&str>,
    max_depth: Option<u32>,
    seed: Option<u64>,
    threads: usize,
    simd: Option<&str>,
    tile: Option<(u32, u32)>,
    crop: Option<[u32; 4]>,
    spp_range: Option<[u32; 2]>,
) -> PyResult<Bound<'py, PyAny>> {
    let level = match simd {
        Some(s) => Isa::parse(s).map_err(err)?,
        None => Isa::from_env().map_err(err)?,
    };
    let overrides = Overrides {
        width,
        height,
        spp,
        integrator: integrator.map(Integrator::parse).transpose().map_err(err)?,
        max_depth,
        seed,
    };
    let (text, scene) = load_scene(py, path, json, &overrides, threads)?;
    let set = &scene.settings;
    let shard = Shard::new(set, tile, crop, spp_range).map_err(err)?;
    if mode == "info" {
        let d = PyDict::new(py);
        d.set_item("width", set.width)?;
        d.set_item("height", set.height)?;
        d.set_item("samples", set.samples_per_pixel())?;
        d.set_item("integrator", set.integrator.name())?;
        return Ok(d.into_any());
    }
    if mode != "image" && mode != "exr" {
        return Err(err(format!("render: mode {mode:?} (image, exr or info)")));
    }
    // `threads` holds for the BVH build too.
    let img = py.detach(|| -> PyResult<_> {
        let world = on_threads(threads, || World::new(&scene)).map_err(err)?;
        let opts = RenderOptions {
            level,
            packet: level,
            threads,
            shard: Some(shard),
            ..Default::default()
        };
        Ok(render_world(&world, &opts, &|_| {}).0)
    })?;
    if mode == "exr" {
        let info = ShardInfo::new(set, &shard, fingerprint(&text, set));
        let bytes = exr_bytes(&img, Some(&info)).map_err(err)?;
        return Ok(PyBytes::new(py, &bytes).into_any());
    }
    Ok(image_array(py, img.width, img.height, &img.rgb)?.into_any())
}

/// The scene's text (for its fingerprint) and the scene, from a file or a JSON dict, with the
/// overrides applied before the settings are checked, loaded on `threads` threads (0: all).
fn load_scene(
    py: Python<'_>,
    path: Option<PathBuf>,
    json: Option<&str>,
    overrides: &Overrides,
    threads: usize,
) -> PyResult<(String, Scene)> {
    let (text, path) = match (path, json) {
        (Some(p), None) => (py.detach(|| Scene::read_text(&p)).map_err(err)?, p),
        (None, Some(j)) => (
            json_to_toml(j)?,
            std::env::current_dir()?.join("<dict scene>"),
        ),
        _ => return Err(err("render: give a scene path or a scene dict")),
    };
    let scene = py
        .detach(|| {
            on_threads(threads, || {
                Scene::from_text_with(&text, &path, |s| overrides.apply(s))
            })
        })
        .map_err(err)?;
    Ok((text, scene))
}

/// `gonio merge` of EXR parts given as (name, bytes): the merged (height, width, 3) image
/// and the merged shard record's attributes.
#[pyfunction]
fn merge_exr<'py>(
    py: Python<'py>,
    parts: Vec<(String, Vec<u8>)>,
) -> PyResult<(Bound<'py, PyArray3<f32>>, Bound<'py, PyDict>)> {
    let (img, info) = py
        .detach(|| -> Result<_, String> {
            // The headers first, then each part's pixels as the merge takes them.
            let names: Vec<&str> = parts.iter().map(|(n, _)| n.as_str()).collect();
            let headers = parts
                .iter()
                .map(|(n, b)| exr_header(b).map_err(|e| format!("{n}: {e}")))
                .collect::<Result<Vec<_>, _>>()?;
            let pixels =
                |k: usize| decode_exr(&parts[k].1).map_err(|e| format!("{}: {e}", names[k]));
            merge_parts(&names, &headers, pixels)
        })
        .map_err(err)?;
    let d = PyDict::new(py);
    d.set_item("size", info.size)?;
    d.set_item("crop", info.crop)?;
    d.set_item("samples", info.samples)?;
    d.set_item("seed", info.seed)?;
    d.set_item("exposure", info.exposure)?;
    Ok((image_array(py, img.width, img.height, &img.rgb)?, d))
}

/// A scene in the TOML schema given as JSON (a Python dict) as TOML text.
fn json_to_toml(json: &str) -> PyResult<String> {
    let v: toml::Value = serde_json::from_str(json)
        .map_err(|e| err(format!("scene dict: {e} (None has no TOML form)")))?;
    toml::to_string(&v).map_err(|e| err(format!("scene dict: {e}")))
}

/// Rows of RGB as a (height, width, 3) array.
fn image_array<'py>(
    py: Python<'py>,
    w: u32,
    h: u32,
    rgb: &[glam::Vec3],
) -> PyResult<Bound<'py, PyArray3<f32>>> {
    let flat: Vec<f32> = rgb.iter().flat_map(|v| v.to_array()).collect();
    flat.to_pyarray(py)
        .reshape([h as usize, w as usize, 3])
        .map_err(err)
}

/// An OpenEXR file's first RGB layer as (height, width, 3) float32, and its text attributes.
#[pyfunction]
fn read_exr<'py>(
    py: Python<'py>,
    path: PathBuf,
) -> PyResult<(Bound<'py, PyArray3<f32>>, Bound<'py, PyDict>)> {
    let img = py.detach(|| read_exr_file(Path::new(&path))).map_err(err)?;
    let attrs = PyDict::new(py);
    for (k, v) in img.attrs() {
        attrs.set_item(k, v)?;
    }
    Ok((image_array(py, img.width, img.height, &img.rgb)?, attrs))
}

#[pymodule]
fn _gonio(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("GonioError", m.py().get_type::<GonioError>())?;
    m.add_class::<Brdf>()?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(_from_bytes, m)?)?;
    m.add_function(wrap_pyfunction!(render, m)?)?;
    m.add_function(wrap_pyfunction!(read_exr, m)?)?;
    m.add_function(wrap_pyfunction!(merge_exr, m)?)?;
    Ok(())
}
