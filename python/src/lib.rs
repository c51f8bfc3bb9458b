//! The native module `voronoi_quality._native`: PyO3 + NumPy bindings of the `voronoi-quality`
//! crate. The Python package (`voronoi_quality/__init__.py`) wraps it with keyword defaults,
//! domain parsing and docstrings; every computation here runs with the GIL released.
//!
//! Memory: images are read in place through their strides (a `GrayView` over the rows of a
//! NumPy array) whenever the pixels of a row are contiguous; the per-cell arrays of a
//! [`PyTessellation`] borrow the tessellation's own buffers (the array's base is the
//! tessellation object, which keeps them alive) and are read-only.

use numpy::ndarray::{Array2, ArrayView1, ArrayView2};
use numpy::{
    npyffi, IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyReadonlyArray2,
    PyReadonlyArrayDyn, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyType};
use std::borrow::Cow;
use std::sync::Arc;

use voronoi_quality::centroidal::{self, Density, LloydOptions};
use voronoi_quality::image::{gray_from_interleaved, ChannelOrder, GrayImage, GrayView};
use voronoi_quality::sites::histogram::{self, SiteCap};
use voronoi_quality::sites::{self, patterns, CannyParams, GfttParams, SiftParams, Thinning};
use voronoi_quality::study::{
    parse_generators, study_config, Generator, ParamValue, StudyConfig, StudyRow, PARAMS,
};
use voronoi_quality::{Error, ErrorKind, Point, Rect, Tessellation, TessellationOptions};

// ---------------------------------------------------------------------------------------------
// Errors

/// The Python class name of an error kind (defined in `voronoi_quality/_errors.py`).
fn class_name(kind: ErrorKind) -> &'static str {
    match kind {
        ErrorKind::NullPointer => "NullPointerError",
        ErrorKind::InvalidArgument => "InvalidArgumentError",
        ErrorKind::NonFinite => "NonFiniteError",
        ErrorKind::OutsideDomain => "OutsideDomainError",
        ErrorKind::Overflow => "SizeOverflowError",
        ErrorKind::IndexOutOfRange => "IndexOutOfRangeError",
        ErrorKind::BufferTooSmall => "BufferTooSmallError",
        ErrorKind::Io => "IoError",
        ErrorKind::Decode => "DecodeError",
        ErrorKind::OutOfMemory => "OutOfMemoryError",
        ErrorKind::LimitExceeded => "LimitExceededError",
        ErrorKind::Internal => "InternalError",
    }
}

/// The library error as an instance of its `voronoi_quality` exception class.
fn py_err(e: Error) -> PyErr {
    Python::with_gil(|py| {
        let cls = py
            .import("voronoi_quality._errors")
            .and_then(|m| m.getattr(class_name(e.kind())))
            .and_then(|c| c.downcast_into::<PyType>().map_err(PyErr::from));
        match cls {
            Ok(cls) => PyErr::from_type(cls, e.message().to_string()),
            Err(_) => PyRuntimeError::new_err(format!("{}: {}", e.kind().name(), e.message())),
        }
    })
}

fn invalid(msg: impl Into<String>) -> PyErr {
    py_err(Error::invalid(msg))
}

trait OrPy<T> {
    fn py(self) -> PyResult<T>;
}

impl<T> OrPy<T> for voronoi_quality::Result<T> {
    fn py(self) -> PyResult<T> {
        self.map_err(py_err)
    }
}

// ---------------------------------------------------------------------------------------------
// Images

/// A gray image taken from a NumPy array: borrowed in place, interleaved colour to convert, or a
/// copy (non-contiguous rows). `_guard` keeps the array borrowed (read-only) while it lives.
struct ImageInput<'py> {
    _guard: Option<PyReadonlyArrayDyn<'py, u8>>,
    src: Source,
}

enum Source {
    /// Rows of `width` bytes `stride` apart starting at `ptr` (`len` bytes in all).
    Gray {
        ptr: *const u8,
        len: usize,
        width: usize,
        height: usize,
        stride: usize,
    },
    /// Interleaved colour rows (`width` pixels of `order.channels()` bytes).
    Colour {
        ptr: *const u8,
        len: usize,
        width: usize,
        height: usize,
        stride: usize,
        order: ChannelOrder,
    },
    Owned(GrayImage),
}

// SAFETY: the pointers refer to the memory of a NumPy array that `_guard` keeps alive and
// borrowed read-only (through numpy's borrow tracking) for as long as the `ImageInput` lives;
// the computations only read it.
unsafe impl Send for Source {}
unsafe impl Sync for Source {}

impl Source {
    /// Runs `f` on the gray view (converting colour first). Call with the GIL released.
    fn with_view<R>(
        &self,
        f: impl FnOnce(&GrayView<'_>) -> voronoi_quality::Result<R>,
    ) -> voronoi_quality::Result<R> {
        match *self {
            Source::Gray {
                ptr,
                len,
                width,
                height,
                stride,
            } => {
                // SAFETY: see `unsafe impl Send for Source`.
                let data = unsafe { std::slice::from_raw_parts(ptr, len) };
                f(&GrayView::new(data, width, height, stride)?)
            }
            Source::Colour {
                ptr,
                len,
                width,
                height,
                stride,
                order,
            } => {
                let data = unsafe { std::slice::from_raw_parts(ptr, len) };
                let g = gray_from_interleaved(data, width, height, stride, order)?;
                f(&g.view())
            }
            Source::Owned(ref g) => f(&g.view()),
        }
    }
}

/// Reads `obj` (a NumPy uint8 array `(H, W)`, `(H, W, 1)`, `(H, W, 3)` or `(H, W, 4)`; BGR(A)
/// unless `rgb`) as a gray image, in place when its rows are contiguous.
fn image_input<'py>(obj: &Bound<'py, PyAny>, rgb: bool, what: &str) -> PyResult<ImageInput<'py>> {
    let untyped = obj.downcast::<PyUntypedArray>().map_err(|_| {
        invalid(format!(
            "{what} must be a NumPy uint8 array of shape (H, W) or (H, W, 3|4), not {}",
            obj.get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_else(|_| "?".into())
        ))
    })?;
    let arr = untyped.downcast::<PyArrayDyn<u8>>().map_err(|_| {
        invalid(format!(
            "{what} must have dtype uint8, not {} (convert with .astype(numpy.uint8))",
            untyped
                .dtype()
                .str()
                .map(|s| s.to_string())
                .unwrap_or_else(|_| "?".into())
        ))
    })?;
    let shape = arr.shape().to_vec();
    let strides = arr.strides().to_vec();
    let ndim = shape.len();
    if ndim != 2 && ndim != 3 {
        return Err(invalid(format!(
            "{what} must have 2 dimensions (H, W) or 3 (H, W, channels), not {ndim} (shape {shape:?})"
        )));
    }
    let (h, w) = (shape[0], shape[1]);
    let cn = if ndim == 3 { shape[2] } else { 1 };
    if ndim == 3 && ![1, 3, 4].contains(&cn) {
        return Err(invalid(format!(
            "{what} has {cn} channels (shape {shape:?}): expected 1, 3 (BGR, or RGB with rgb=True) or 4"
        )));
    }
    if h == 0 || w == 0 {
        return Err(invalid(format!(
            "{what} has zero size (shape {shape:?}): width and height must be positive"
        )));
    }
    let guard = arr
        .try_readonly()
        .map_err(|e| invalid(format!("{what}: {e}")))?;
    let ptr = arr.data() as *const u8;
    // In-place: pixels (and channels) contiguous within a row, rows a non-negative stride apart.
    let row_contiguous = if ndim == 2 {
        strides[1] == 1 || w == 1
    } else {
        (strides[2] == 1 || cn == 1) && (strides[1] == cn as isize || w == 1)
    };
    let row_bytes = w * cn;
    let stride_ok = strides[0] >= row_bytes as isize || h == 1;
    let order = match (cn, rgb) {
        (3, false) => Some(ChannelOrder::Bgr),
        (3, true) => Some(ChannelOrder::Rgb),
        (4, false) => Some(ChannelOrder::Bgra),
        (4, true) => Some(ChannelOrder::Rgba),
        _ => None,
    };
    if row_contiguous && stride_ok {
        let stride = if h == 1 {
            row_bytes
        } else {
            strides[0] as usize
        };
        let len = stride * (h - 1) + row_bytes;
        let src = match order {
            None => Source::Gray {
                ptr,
                len,
                width: w,
                height: h,
                stride,
            },
            Some(order) => Source::Colour {
                ptr,
                len,
                width: w,
                height: h,
                stride,
                order,
            },
        };
        return Ok(ImageInput {
            _guard: Some(guard),
            src,
        });
    }
    // A copy in C order (a column step, reversed rows, a transposed array, ...).
    let view = guard.as_array();
    let flat: Vec<u8> = view.iter().copied().collect();
    let img = match order {
        None => GrayImage::from_vec(flat, w, h).py()?,
        Some(order) => gray_from_interleaved(&flat, w, h, row_bytes, order).py()?,
    };
    Ok(ImageInput {
        _guard: None,
        src: Source::Owned(img),
    })
}

/// Runs `f` on the gray view of `obj` with the GIL released.
fn on_image<R: Send>(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    rgb: bool,
    f: impl FnOnce(&GrayView<'_>) -> voronoi_quality::Result<R> + Send,
) -> PyResult<R> {
    let input = image_input(obj, rgb, "image")?;
    let src = &input.src;
    py.allow_threads(|| src.with_view(f)).py()
}

/// Whether `image` would be read in place (no copy): a diagnostic for tests and users.
#[pyfunction]
#[pyo3(signature = (image, rgb = false))]
fn _reads_in_place(image: &Bound<'_, PyAny>, rgb: bool) -> PyResult<bool> {
    Ok(!matches!(
        image_input(image, rgb, "image")?.src,
        Source::Owned(_)
    ))
}

/// The gray image of `image` (OpenCV's BGR2GRAY weights for colour), as a new (H, W) array.
#[pyfunction]
#[pyo3(signature = (image, rgb = false))]
fn to_gray<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    rgb: bool,
) -> PyResult<Bound<'py, PyArray2<u8>>> {
    let g = on_image(py, image, rgb, |v| Ok(v.to_image()))?;
    gray_array(py, g)
}

fn gray_array(py: Python<'_>, g: GrayImage) -> PyResult<Bound<'_, PyArray2<u8>>> {
    let (w, h) = (g.width(), g.height());
    let a = Array2::from_shape_vec((h, w), g.into_vec()).map_err(|e| invalid(e.to_string()))?;
    Ok(a.into_pyarray(py))
}

/// Loads an image file (PNG, JPEG, PNM, TIFF, BMP, WebP) as an (H, W) uint8 gray array: the
/// pixels of OpenCV 4.6's `cv2.cvtColor(cv2.imread(path), cv2.COLOR_BGR2GRAY)` (JPEG through
/// libjpeg-turbo's decoder with its EXIF orientation applied, 16-bit samples reduced to their
/// high byte). `lenient=True` decodes truncated or corrupt files as OpenCV does instead of
/// raising `DecodeError`; `ignore_orientation=True` keeps a JPEG's stored orientation
/// (`cv2.IMREAD_IGNORE_ORIENTATION`).
#[pyfunction]
#[pyo3(signature = (path, *, lenient = false, ignore_orientation = false))]
fn load_image(
    py: Python<'_>,
    path: std::path::PathBuf,
    lenient: bool,
    ignore_orientation: bool,
) -> PyResult<Bound<'_, PyArray2<u8>>> {
    let options = voronoi_quality::image::LoadOptions {
        lenient,
        ignore_orientation,
        ..Default::default()
    };
    let g = py
        .allow_threads(|| GrayImage::load_with_options(&path, &options))
        .py()?;
    gray_array(py, g)
}

// ---------------------------------------------------------------------------------------------
// Points

/// `(N, 2)` float64 points, borrowed when C-contiguous and aligned.
struct PointsInput<'py> {
    _guard: PyReadonlyArray2<'py, f64>,
    data: PointsData,
}

enum PointsData {
    Borrowed(*const Point, usize),
    Owned(Vec<Point>),
}

// SAFETY: the pointer refers to the array `_guard` keeps alive and borrowed read-only.
unsafe impl Send for PointsData {}
unsafe impl Sync for PointsData {}

impl PointsData {
    fn slice(&self) -> &[Point] {
        match self {
            // SAFETY: `Point` is `repr(C)` `{x: f64, y: f64}`: a C-contiguous aligned (N, 2)
            // float64 array is `N` points.
            PointsData::Borrowed(p, n) => unsafe { std::slice::from_raw_parts(*p, *n) },
            PointsData::Owned(v) => v,
        }
    }
}

fn points_input<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<PointsInput<'py>> {
    let arr = obj.downcast::<PyArray2<f64>>().map_err(|_| {
        let desc = match obj.downcast::<PyUntypedArray>() {
            Ok(a) => format!(
                "an array of dtype {} and shape {:?}",
                a.dtype()
                    .str()
                    .map(|s| s.to_string())
                    .unwrap_or_else(|_| "?".into()),
                a.shape()
            ),
            Err(_) => "not an array".into(),
        };
        invalid(format!(
            "{what} must be a float64 array of shape (N, 2), got {desc}"
        ))
    })?;
    if arr.shape()[1] != 2 {
        return Err(invalid(format!(
            "{what} must have shape (N, 2), not {:?}",
            arr.shape()
        )));
    }
    let guard = arr
        .try_readonly()
        .map_err(|e| invalid(format!("{what}: {e}")))?;
    let n = arr.shape()[0];
    let ptr = arr.data() as *const f64;
    let data =
        if arr.is_c_contiguous() && (ptr as usize).is_multiple_of(std::mem::align_of::<Point>()) {
            PointsData::Borrowed(ptr as *const Point, n)
        } else {
            let v = guard.as_array();
            PointsData::Owned((0..n).map(|k| Point::new(v[[k, 0]], v[[k, 1]])).collect())
        };
    Ok(PointsInput {
        _guard: guard,
        data,
    })
}

fn points_array(py: Python<'_>, pts: Vec<Point>) -> Bound<'_, PyArray2<f64>> {
    let n = pts.len();
    let flat: Vec<f64> = pts.iter().flat_map(|p| [p.x, p.y]).collect();
    Array2::from_shape_vec((n, 2), flat)
        .expect("n x 2")
        .into_pyarray(py)
}

fn rect(domain: (f64, f64, f64, f64)) -> Rect {
    Rect::new(domain.0, domain.1, domain.2, domain.3)
}

// ---------------------------------------------------------------------------------------------
// Tessellation

/// A clipped Voronoi tessellation (`voronoi_quality.tessellate`). Immutable; its arrays borrow
/// its buffers.
#[pyclass(name = "Tessellation", module = "voronoi_quality._native", frozen)]
struct PyTessellation {
    inner: Arc<Tessellation>,
}

/// A read-only NumPy view of `data` whose base is `owner` (keeping `data` alive).
fn borrowed<'py, T: numpy::Element, D: numpy::ndarray::Dimension>(
    owner: &Bound<'py, PyAny>,
    view: numpy::ndarray::ArrayView<'_, T, D>,
) -> Bound<'py, numpy::PyArray<T, D>> {
    // SAFETY: `view` points into a buffer of an `Arc<Tessellation>` held by the frozen `owner`,
    // never modified nor reallocated while `owner` lives; the array holds a reference to
    // `owner` as its base. The array is made read-only so that Python cannot write into it.
    unsafe {
        let a = numpy::PyArray::borrow_from_array(&view, owner.clone());
        (*a.as_array_ptr()).flags &= !npyffi::flags::NPY_ARRAY_WRITEABLE;
        a
    }
}

#[pymethods]
impl PyTessellation {
    /// Number of cells (distinct sites).
    #[getter]
    fn cell_count(&self) -> usize {
        self.inner.cell_count()
    }

    /// Number of input sites.
    #[getter]
    fn input_count(&self) -> usize {
        self.inner.input_count()
    }

    fn __len__(&self) -> usize {
        self.inner.cell_count()
    }

    /// The domain rectangle `(x_min, y_min, x_max, y_max)`.
    #[getter]
    fn domain(&self) -> (f64, f64, f64, f64) {
        let d = self.inner.domain();
        (d.x_min, d.y_min, d.x_max, d.y_max)
    }

    /// Cell areas, float64 `(cells,)`.
    #[getter]
    fn areas<'py>(slf: &Bound<'py, Self>) -> Bound<'py, PyArray1<f64>> {
        borrowed(slf.as_any(), ArrayView1::from(slf.get().inner.areas()))
    }

    /// Cell perimeters, float64 `(cells,)`.
    #[getter]
    fn perimeters<'py>(slf: &Bound<'py, Self>) -> Bound<'py, PyArray1<f64>> {
        borrowed(slf.as_any(), ArrayView1::from(slf.get().inner.perimeters()))
    }

    /// Cell qualities `q = 4 tan(pi/n) A / sum(l_i^2)`, float64 `(cells,)`.
    #[getter]
    fn quality<'py>(slf: &Bound<'py, Self>) -> Bound<'py, PyArray1<f64>> {
        borrowed(slf.as_any(), ArrayView1::from(slf.get().inner.qualities()))
    }

    /// Whether each cell touches the domain border, bool `(cells,)`.
    #[getter]
    fn on_border<'py>(slf: &Bound<'py, Self>) -> Bound<'py, PyArray1<bool>> {
        borrowed(slf.as_any(), ArrayView1::from(slf.get().inner.on_border()))
    }

    /// The site of each cell, float64 `(cells, 2)`.
    #[getter]
    fn sites<'py>(slf: &Bound<'py, Self>) -> Bound<'py, PyArray2<f64>> {
        borrowed(slf.as_any(), point_view(slf.get().inner.sites()))
    }

    /// All cell vertices, counter-clockwise per cell, float64 `(total_vertices, 2)`; cell `c`
    /// has rows `offsets[c]:offsets[c + 1]`.
    #[getter]
    fn vertices<'py>(slf: &Bound<'py, Self>) -> Bound<'py, PyArray2<f64>> {
        borrowed(slf.as_any(), point_view(slf.get().inner.vertices()))
    }

    /// Vertex offsets, uint32 `(cells + 1,)`.
    #[getter]
    fn offsets<'py>(slf: &Bound<'py, Self>) -> Bound<'py, PyArray1<u32>> {
        borrowed(slf.as_any(), ArrayView1::from(slf.get().inner.offsets()))
    }

    /// Edge labels, int32 `(total_vertices,)`: the edge from vertex `k` to the next one of its
    /// cell is shared with cell `labels[k]` (>= 0), or lies on the border (< 0: -1 y_min,
    /// -2 x_max, -3 y_max, -4 x_min).
    #[getter]
    fn labels<'py>(slf: &Bound<'py, Self>) -> Bound<'py, PyArray1<i32>> {
        borrowed(
            slf.as_any(),
            ArrayView1::from(slf.get().inner.edge_labels()),
        )
    }

    /// The cell of each input site, uint32 `(input_count,)` (duplicate sites share a cell).
    #[getter]
    fn site_cell<'py>(slf: &Bound<'py, Self>) -> Bound<'py, PyArray1<u32>> {
        borrowed(
            slf.as_any(),
            ArrayView1::from(slf.get().inner.input_cells()),
        )
    }

    /// `q_all`: the mean cell quality.
    #[getter]
    fn q_all(&self) -> f64 {
        self.inner.mean_quality()
    }

    /// The quality summary: a dict with count, q_all (mean), interior_count, interior_q_all,
    /// min, max, std_dev and the histogram of q over [0, 1] in `bins` bins.
    #[pyo3(signature = (bins = 10))]
    fn summary<'py>(&self, py: Python<'py>, bins: usize) -> PyResult<Bound<'py, PyDict>> {
        if bins == 0 {
            return Err(invalid("bins must be at least 1"));
        }
        let t = self.inner.clone();
        let s = py.allow_threads(move || t.summary(bins)).map_err(py_err)?;
        let d = PyDict::new(py);
        d.set_item("count", s.count)?;
        d.set_item("q_all", s.mean)?;
        d.set_item("interior_count", s.interior_count)?;
        d.set_item(
            "interior_q_all",
            if s.interior_count > 0 {
                s.interior_mean
            } else {
                f64::NAN
            },
        )?;
        d.set_item("min", s.min)?;
        d.set_item("max", s.max)?;
        d.set_item("std_dev", s.std_dev)?;
        d.set_item("histogram", s.histogram)?;
        Ok(d)
    }

    /// Cell `c` as a dict: site, vertices (a new (n, 2) array), labels, neighbors, area,
    /// perimeter, quality, on_border.
    fn cell<'py>(&self, py: Python<'py>, c: usize) -> PyResult<Bound<'py, PyDict>> {
        let cell = self.inner.cell(c).ok_or_else(|| {
            py_err(Error::index(format!(
                "cell {c} out of range ({} cells)",
                self.inner.cell_count()
            )))
        })?;
        let d = PyDict::new(py);
        d.set_item("site", (cell.site.x, cell.site.y))?;
        d.set_item("vertices", points_array(py, cell.vertices.to_vec()))?;
        d.set_item("labels", cell.edge_labels.to_vec())?;
        d.set_item("neighbors", cell.neighbors().collect::<Vec<usize>>())?;
        d.set_item("area", cell.area)?;
        d.set_item("perimeter", cell.perimeter)?;
        d.set_item("quality", cell.quality)?;
        d.set_item("on_border", cell.on_border)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let d = self.inner.domain();
        format!(
            "<Tessellation: {} cells of {} sites in [{}, {}] x [{}, {}], q_all {:.6}>",
            self.inner.cell_count(),
            self.inner.input_count(),
            d.x_min,
            d.x_max,
            d.y_min,
            d.y_max,
            self.inner.mean_quality()
        )
    }
}

fn point_view(p: &[Point]) -> ArrayView2<'_, f64> {
    // SAFETY: `Point` is `repr(C)` with two f64 fields: `p` is `p.len() x 2` contiguous f64.
    unsafe { ArrayView2::from_shape_ptr((p.len(), 2), p.as_ptr() as *const f64) }
}

/// The clipped Voronoi tessellation of `points` ((N, 2) float64) in `domain`.
#[pyfunction]
#[pyo3(signature = (points, domain, threads = 0))]
fn tessellate(
    py: Python<'_>,
    points: &Bound<'_, PyAny>,
    domain: (f64, f64, f64, f64),
    threads: usize,
) -> PyResult<PyTessellation> {
    let input = points_input(points, "points")?;
    let data = &input.data;
    let t = py
        .allow_threads(|| {
            Tessellation::with_options(
                data.slice(),
                rect(domain),
                &TessellationOptions {
                    threads,
                    ..Default::default()
                },
            )
        })
        .py()?;
    Ok(PyTessellation { inner: Arc::new(t) })
}

// ---------------------------------------------------------------------------------------------
// Site generators

/// `cv::goodFeaturesToTrack` corners (no mask), strongest first, (N, 2) float64.
#[pyfunction]
#[pyo3(signature = (image, max_corners = 0, quality_level = 0.01, min_distance = 1.0, block_size = 3, gradient_size = 3, use_harris = false, k = 0.04, rgb = false))]
#[allow(clippy::too_many_arguments)]
fn good_features_to_track<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    max_corners: usize,
    quality_level: f64,
    min_distance: f64,
    block_size: usize,
    gradient_size: usize,
    use_harris: bool,
    k: f64,
    rgb: bool,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let p = GfttParams {
        max_corners,
        quality_level,
        min_distance,
        block_size,
        gradient_size,
        use_harris,
        k,
    };
    let pts = on_image(py, image, rgb, |v| sites::good_features_to_track(v, &p))?;
    Ok(points_array(py, pts))
}

fn float_map(py: Python<'_>, m: voronoi_quality::image::FloatImage) -> Bound<'_, PyArray2<f32>> {
    let (w, h) = (m.width(), m.height());
    Array2::from_shape_vec((h, w), m.as_slice().to_vec())
        .expect("h x w")
        .into_pyarray(py)
}

/// The response map of `cv::cornerHarris(image, dst, block_size, ksize, k)`, float32 (H, W).
#[pyfunction]
#[pyo3(signature = (image, block_size = 3, ksize = 3, k = 0.04, rgb = false))]
fn corner_harris<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    block_size: usize,
    ksize: usize,
    k: f64,
    rgb: bool,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let m = on_image(py, image, rgb, |v| {
        sites::corner_harris(v, block_size, ksize, k)
    })?;
    Ok(float_map(py, m))
}

/// The map of `cv::cornerMinEigenVal(image, dst, block_size, ksize)`, float32 (H, W).
#[pyfunction]
#[pyo3(signature = (image, block_size = 3, ksize = 3, rgb = false))]
fn corner_min_eigen_val<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    block_size: usize,
    ksize: usize,
    rgb: bool,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let m = on_image(py, image, rgb, |v| {
        sites::corner_min_eigen_val(v, block_size, ksize)
    })?;
    Ok(float_map(py, m))
}

/// The 3x3 maxima of the Harris response above `quality_level` times its maximum, strongest
/// first, (N, 2) float64 (`vq_harris_maxima`).
#[pyfunction]
#[pyo3(signature = (image, block_size = 3, ksize = 3, k = 0.04, quality_level = 0.01, rgb = false))]
fn harris_maxima<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    block_size: usize,
    ksize: usize,
    k: f64,
    quality_level: f64,
    rgb: bool,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let pts = on_image(py, image, rgb, |v| {
        voronoi_quality::error::check_finite(quality_level, || "quality level".into())?;
        if quality_level <= 0.0 {
            return Err(Error::invalid("quality level must be positive"));
        }
        let map = sites::corner_harris(v, block_size, ksize, k)?;
        Ok(sites::response_maxima(&map, quality_level)
            .into_iter()
            .map(|(x, y)| Point::new(x as f64, y as f64))
            .collect::<Vec<_>>())
    })?;
    Ok(points_array(py, pts))
}

fn canny_params(low: f64, high: f64, aperture_size: usize, l2_gradient: bool) -> CannyParams {
    CannyParams {
        low,
        high,
        aperture_size,
        l2_gradient,
    }
}

/// The edge map of `cv::Canny(image, edges, low, high, aperture_size, l2_gradient)`: uint8
/// (H, W), 0 or 255.
#[pyfunction]
#[pyo3(signature = (image, low = 50.0, high = 150.0, aperture_size = 3, l2_gradient = false, rgb = false))]
fn canny<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    low: f64,
    high: f64,
    aperture_size: usize,
    l2_gradient: bool,
    rgb: bool,
) -> PyResult<Bound<'py, PyArray2<u8>>> {
    let p = canny_params(low, high, aperture_size, l2_gradient);
    let g = on_image(py, image, rgb, |v| sites::canny(v, &p))?;
    gray_array(py, g)
}

/// The Canny edge pixels in raster order, thinned: `thinning` "none", "every_kth" (every
/// `thinning_value`-th) or "at_most" (at most `thinning_value`, spread evenly).
#[pyfunction]
#[pyo3(signature = (image, low = 50.0, high = 150.0, aperture_size = 3, l2_gradient = false, thinning = "none", thinning_value = 0, rgb = false))]
#[allow(clippy::too_many_arguments)]
fn canny_sites<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    low: f64,
    high: f64,
    aperture_size: usize,
    l2_gradient: bool,
    thinning: &str,
    thinning_value: usize,
    rgb: bool,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let th = match thinning {
        "none" => Thinning::None,
        "every_kth" => Thinning::EveryKth(thinning_value),
        "at_most" => Thinning::AtMost(thinning_value),
        other => {
            return Err(invalid(format!(
                "thinning is {other:?}: expected \"none\", \"every_kth\" or \"at_most\""
            )))
        }
    };
    let p = canny_params(low, high, aperture_size, l2_gradient);
    let pts = on_image(py, image, rgb, |v| sites::canny_sites(v, &p, th))?;
    Ok(points_array(py, pts))
}

/// DoG keypoints as OpenCV's `SIFT::detect`: a dict of 1-D arrays x, y, sigma, size (float64),
/// octave, layer (int32), response, angle (float64, degrees as OpenCV's `KeyPoint::angle`; -1
/// with `orientations=False`), packed_octave (int32, OpenCV's `KeyPoint::octave`), sorted by x,
/// y, size, angle. With orientations a keypoint appears once per dominant orientation, as in
/// OpenCV, and `n_features` counts those repetitions.
#[pyfunction]
#[pyo3(signature = (image, n_features = 0, n_octave_layers = 3, contrast_threshold = 0.04, edge_threshold = 10.0, sigma = 1.6, upsample = true, rgb = false, orientations = true))]
#[allow(clippy::too_many_arguments)]
fn detect_keypoints<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    n_features: usize,
    n_octave_layers: usize,
    contrast_threshold: f64,
    edge_threshold: f64,
    sigma: f64,
    upsample: bool,
    rgb: bool,
    orientations: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let p = SiftParams {
        n_features,
        n_octave_layers,
        contrast_threshold,
        edge_threshold,
        sigma,
        upsample,
        orientations,
    };
    let kps = on_image(py, image, rgb, |v| sites::detect_keypoints(v, &p))?;
    let d = PyDict::new(py);
    let col = |f: fn(&sites::Keypoint) -> f64| kps.iter().map(f).collect::<Vec<f64>>();
    d.set_item("x", col(|k| k.x).into_pyarray(py))?;
    d.set_item("y", col(|k| k.y).into_pyarray(py))?;
    d.set_item("sigma", col(|k| k.sigma).into_pyarray(py))?;
    d.set_item("size", col(|k| k.size).into_pyarray(py))?;
    let int_col = |f: fn(&sites::Keypoint) -> i32| kps.iter().map(f).collect::<Vec<i32>>();
    d.set_item("octave", int_col(|k| k.octave).into_pyarray(py))?;
    d.set_item("layer", int_col(|k| k.layer).into_pyarray(py))?;
    d.set_item("response", col(|k| k.response).into_pyarray(py))?;
    d.set_item("angle", col(|k| k.angle).into_pyarray(py))?;
    d.set_item(
        "packed_octave",
        int_col(|k| k.packed_octave).into_pyarray(py),
    )?;
    Ok(d)
}

/// The keypoint sites: the distinct keypoint positions, (N, 2) float64.
#[pyfunction]
#[pyo3(signature = (image, n_features = 0, n_octave_layers = 3, contrast_threshold = 0.04, edge_threshold = 10.0, sigma = 1.6, upsample = true, rgb = false))]
#[allow(clippy::too_many_arguments)]
fn keypoint_sites<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    n_features: usize,
    n_octave_layers: usize,
    contrast_threshold: f64,
    edge_threshold: f64,
    sigma: f64,
    upsample: bool,
    rgb: bool,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let p = SiftParams {
        n_features,
        n_octave_layers,
        contrast_threshold,
        edge_threshold,
        sigma,
        upsample,
        orientations: true,
    };
    let pts = on_image(py, image, rgb, |v| sites::keypoint_sites(v, &p))?;
    Ok(points_array(py, pts))
}

fn cap(max_count: usize, min_spacing: f64) -> SiteCap {
    SiteCap {
        max_count,
        min_spacing,
    }
}

/// Modal sites: the pixels at the most frequent intensity, capped.
#[pyfunction]
#[pyo3(signature = (image, max_count = 0, min_spacing = 0.0, rgb = false))]
fn modal_sites<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    max_count: usize,
    min_spacing: f64,
    rgb: bool,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let c = cap(max_count, min_spacing);
    let pts = on_image(py, image, rgb, |v| histogram::modal_sites(v, c))?;
    Ok(points_array(py, pts))
}

/// Extrema sites: the pixels at the minimum intensity, then those at the maximum.
#[pyfunction]
#[pyo3(signature = (image, max_count = 0, min_spacing = 0.0, rgb = false))]
fn extrema_sites<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    max_count: usize,
    min_spacing: f64,
    rgb: bool,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let c = cap(max_count, min_spacing);
    let pts = on_image(py, image, rgb, |v| histogram::extrema_sites(v, c))?;
    Ok(points_array(py, pts))
}

/// Dominant (displaced-modal) sites: the pixels at `M - a`, or `M + a` when `a > M`.
#[pyfunction]
#[pyo3(signature = (image, a = 10, max_count = 0, min_spacing = 0.0, rgb = false))]
fn dominant_sites<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    a: u32,
    max_count: usize,
    min_spacing: f64,
    rgb: bool,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let c = cap(max_count, min_spacing);
    let pts = on_image(py, image, rgb, |v| histogram::dominant_sites(v, a, c))?;
    Ok(points_array(py, pts))
}

/// The modal intensity M of the image.
#[pyfunction]
#[pyo3(signature = (image, rgb = false))]
fn modal_intensity(py: Python<'_>, image: &Bound<'_, PyAny>, rgb: bool) -> PyResult<u8> {
    on_image(py, image, rgb, |v| Ok(histogram::modal_intensity(v)))
}

/// `n` uniform random sites (SplitMix64 from `seed`).
#[pyfunction]
#[pyo3(signature = (domain, n, seed = 1))]
fn uniform_random(
    py: Python<'_>,
    domain: (f64, f64, f64, f64),
    n: usize,
    seed: u64,
) -> PyResult<Bound<'_, PyArray2<f64>>> {
    let pts = py
        .allow_threads(|| patterns::uniform_random(rect(domain), n, seed))
        .py()?;
    Ok(points_array(py, pts))
}

/// A square grid of spacing `spacing`, centred in the domain, row-major.
#[pyfunction]
fn square_grid(
    py: Python<'_>,
    domain: (f64, f64, f64, f64),
    spacing: f64,
) -> PyResult<Bound<'_, PyArray2<f64>>> {
    let pts = py
        .allow_threads(|| patterns::square_grid(rect(domain), spacing))
        .py()?;
    Ok(points_array(py, pts))
}

/// A hexagonal lattice with nearest-neighbour distance `spacing`, centred in the domain.
#[pyfunction]
fn hexagonal_lattice(
    py: Python<'_>,
    domain: (f64, f64, f64, f64),
    spacing: f64,
) -> PyResult<Bound<'_, PyArray2<f64>>> {
    let pts = py
        .allow_threads(|| patterns::hexagonal_lattice(rect(domain), spacing))
        .py()?;
    Ok(points_array(py, pts))
}

/// A jittered grid: one site per grid cell, displaced by up to `jitter / 2` cell sizes.
#[pyfunction]
#[pyo3(signature = (domain, spacing, jitter = 1.0, seed = 1))]
fn jittered_grid(
    py: Python<'_>,
    domain: (f64, f64, f64, f64),
    spacing: f64,
    jitter: f64,
    seed: u64,
) -> PyResult<Bound<'_, PyArray2<f64>>> {
    let pts = py
        .allow_threads(|| patterns::jittered_grid(rect(domain), spacing, jitter, seed))
        .py()?;
    Ok(points_array(py, pts))
}

/// Poisson-disk sites (Bridson) at least `radius` apart.
#[pyfunction]
#[pyo3(signature = (domain, radius, attempts = 30, seed = 1))]
fn poisson_disk(
    py: Python<'_>,
    domain: (f64, f64, f64, f64),
    radius: f64,
    attempts: usize,
    seed: u64,
) -> PyResult<Bound<'_, PyArray2<f64>>> {
    let pts = py
        .allow_threads(|| patterns::poisson_disk(rect(domain), radius, attempts, seed))
        .py()?;
    Ok(points_array(py, pts))
}

/// Sets the number of threads of the site generators (0: all cores).
#[pyfunction]
fn set_num_threads(n: usize) {
    sites::set_num_threads(n);
}

// ---------------------------------------------------------------------------------------------
// Densities, Lloyd, SSIM

/// A pixel density on the domain of a `width x height` image, for the Lloyd steps.
#[pyclass(name = "Density", module = "voronoi_quality._native", frozen)]
struct PyDensity {
    inner: Arc<Density>,
}

#[pymethods]
impl PyDensity {
    /// The uniform density (rho = 1) of a `width x height` image.
    #[staticmethod]
    fn uniform(width: usize, height: usize) -> PyResult<Self> {
        Ok(PyDensity {
            inner: Arc::new(Density::uniform(width, height).py()?),
        })
    }

    /// `rho = max(I, floor)` (or `max(255 - I, floor)` when `inverted`) of a uint8 image.
    #[staticmethod]
    #[pyo3(signature = (image, floor = 1.0, inverted = false, rgb = false))]
    fn intensity(
        py: Python<'_>,
        image: &Bound<'_, PyAny>,
        floor: f64,
        inverted: bool,
        rgb: bool,
    ) -> PyResult<Self> {
        let d = on_image(py, image, rgb, |v| {
            // The density reads rows `stride` apart: the view's buffer, in place.
            let (w, h, stride) = (v.width(), v.height(), v.stride());
            let data = view_bytes(v);
            if inverted {
                Density::inverted_intensity(data, w, h, stride, floor)
            } else {
                Density::intensity(data, w, h, stride, floor)
            }
        })?;
        Ok(PyDensity { inner: Arc::new(d) })
    }

    /// `rho = max(v, floor)` of a float32 (H, W) map (finite, non-negative values).
    #[staticmethod]
    #[pyo3(signature = (values, floor = 0.0))]
    fn from_array(py: Python<'_>, values: &Bound<'_, PyAny>, floor: f64) -> PyResult<Self> {
        let arr = values.downcast::<PyArray2<f32>>().map_err(|_| {
            invalid("values must be a float32 array of shape (H, W) (use .astype(numpy.float32))")
        })?;
        let ro = arr
            .try_readonly()
            .map_err(|e| invalid(format!("values: {e}")))?;
        let (h, w) = (arr.shape()[0], arr.shape()[1]);
        let flat: Cow<'_, [f32]> = match ro.as_slice() {
            Ok(s) => Cow::Borrowed(s),
            Err(_) => Cow::Owned(ro.as_array().iter().copied().collect()),
        };
        let d = py
            .allow_threads(|| Density::from_f32(&flat, w, h, w, floor))
            .py()?;
        Ok(PyDensity { inner: Arc::new(d) })
    }

    /// Image width.
    #[getter]
    fn width(&self) -> usize {
        self.inner.width()
    }

    /// Image height.
    #[getter]
    fn height(&self) -> usize {
        self.inner.height()
    }

    /// The integral of the density over the domain.
    #[getter]
    fn total_mass(&self) -> f64 {
        self.inner.total_mass()
    }

    /// The domain `(x_min, y_min, x_max, y_max)`.
    #[getter]
    fn domain(&self) -> (f64, f64, f64, f64) {
        let d = self.inner.domain();
        (d.x_min, d.y_min, d.x_max, d.y_max)
    }

    fn __repr__(&self) -> String {
        format!(
            "<Density {} x {}, total mass {}>",
            self.inner.width(),
            self.inner.height(),
            self.inner.total_mass()
        )
    }
}

/// The bytes of a view from its first pixel: `stride * (height - 1) + width` of them.
fn view_bytes<'a>(v: &GrayView<'a>) -> &'a [u8] {
    let first = v.row(0);
    let len = v.stride() * (v.height() - 1) + v.width();
    // SAFETY: row 0 starts at the first byte of the view's buffer, which holds at least
    // `stride * (height - 1) + width` bytes (checked by GrayView::new); `v.row(0)` borrows it
    // for `'a`.
    unsafe { std::slice::from_raw_parts(first.as_ptr(), len) }
}

/// Lloyd's algorithm under `density`: returns (sites (M, 2), steps dict of arrays energy,
/// q_all, max_move, converged).
#[pyfunction]
#[pyo3(signature = (points, density, max_iterations = 100, tolerance = 0.01, threads = 0))]
fn lloyd<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    density: &PyDensity,
    max_iterations: usize,
    tolerance: f64,
    threads: usize,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyDict>, bool)> {
    let input = points_input(points, "points")?;
    let data = &input.data;
    let d = density.inner.clone();
    let o = LloydOptions {
        max_iterations,
        tolerance,
        threads,
    };
    let r = py
        .allow_threads(|| centroidal::lloyd(data.slice(), &d, &o))
        .py()?;
    let steps = PyDict::new(py);
    let col = |f: fn(&centroidal::LloydStep) -> f64| r.steps.iter().map(f).collect::<Vec<f64>>();
    steps.set_item("energy", col(|s| s.energy).into_pyarray(py))?;
    steps.set_item("q_all", col(|s| s.q_all).into_pyarray(py))?;
    steps.set_item("max_move", col(|s| s.max_move).into_pyarray(py))?;
    Ok((points_array(py, r.sites.clone()), steps, r.converged))
}

/// The centroid sites after `steps` Lloyd iterations (the paper's section 4.4).
#[pyfunction]
#[pyo3(signature = (points, density, steps = 1))]
fn centroid_sites<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    density: &PyDensity,
    steps: usize,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let input = points_input(points, "points")?;
    let data = &input.data;
    let d = density.inner.clone();
    let pts = py
        .allow_threads(|| centroidal::centroid_sites(data.slice(), &d, steps))
        .py()?;
    Ok(points_array(py, pts))
}

/// The Lloyd energy of a tessellation under a density (same domain).
#[pyfunction]
fn energy(py: Python<'_>, tessellation: &PyTessellation, density: &PyDensity) -> PyResult<f64> {
    let t = tessellation.inner.clone();
    let d = density.inner.clone();
    py.allow_threads(|| centroidal::energy(&t, &d)).py()
}

/// Per input site: (mass, centroid (N, 2), energy) of its cell under `density`.
#[pyfunction]
#[pyo3(signature = (points, density, threads = 0))]
#[allow(clippy::type_complexity)]
fn cell_moments<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    density: &PyDensity,
    threads: usize,
) -> PyResult<(
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<f64>>,
)> {
    let input = points_input(points, "points")?;
    let data = &input.data;
    let d = density.inner.clone();
    let (mass, cen, en) = py
        .allow_threads(|| {
            let t = Tessellation::with_options(
                data.slice(),
                d.domain(),
                &TessellationOptions {
                    threads,
                    ..Default::default()
                },
            )?;
            let m = centroidal::cell_moments(&t, &d, threads)?;
            let mut mass = Vec::with_capacity(t.input_count());
            let mut cen = Vec::with_capacity(t.input_count());
            let mut en = Vec::with_capacity(t.input_count());
            for &c in t.input_cells() {
                let c = m[c as usize];
                mass.push(c.mass);
                cen.push(c.centroid);
                en.push(c.energy);
            }
            Ok::<_, Error>((mass, cen, en))
        })
        .py()?;
    Ok((
        mass.into_pyarray(py),
        points_array(py, cen),
        en.into_pyarray(py),
    ))
}

/// SSIM (Wang et al. 2004, as scikit-image computes it): the mean, and with `full` the map.
#[pyfunction]
#[pyo3(signature = (a, b, full = false, rgb = false))]
fn ssim<'py>(
    py: Python<'py>,
    a: &Bound<'py, PyAny>,
    b: &Bound<'py, PyAny>,
    full: bool,
    rgb: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let ia = image_input(a, rgb, "a")?;
    let ib = image_input(b, rgb, "b")?;
    let (sa, sb) = (&ia.src, &ib.src);
    let s = py
        .allow_threads(|| sa.with_view(|va| sb.with_view(|vb| voronoi_quality::ssim::ssim(va, vb))))
        .py()?;
    if !full {
        return Ok(s.mean.into_pyobject(py)?.into_any());
    }
    let map = Array2::from_shape_vec((s.height, s.width), s.map)
        .map_err(|e| invalid(e.to_string()))?
        .into_pyarray(py);
    Ok((s.mean, map).into_pyobject(py)?.into_any())
}

// ---------------------------------------------------------------------------------------------
// Study

/// A study configuration from the Python arguments (values in their text form).
fn make_config(
    generators: Option<Vec<String>>,
    params: Vec<(String, String)>,
    sweep: Vec<(String, String)>,
    centroidal: Option<String>,
) -> voronoi_quality::Result<StudyConfig> {
    let mut c = StudyConfig::default();
    if let Some(g) = generators {
        c.generators = parse_generators(&g)?;
    }
    for (k, v) in &params {
        c.params.set(k, v)?;
    }
    if let Some(steps) = centroidal {
        c.params.set("lloyd.steps", &steps)?;
    }
    for (k, v) in &sweep {
        c.sweep.add(k, v)?;
    }
    Ok(c)
}

fn value_py<'py>(py: Python<'py>, v: &ParamValue) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        ParamValue::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        ParamValue::Uint(u) => u.into_pyobject(py)?.into_any(),
        ParamValue::Float(x) => x.into_pyobject(py)?.into_any(),
        ParamValue::Choice(s) => s.into_pyobject(py)?.into_any(),
        ParamValue::UintList(l) => PyList::new(py, l)?.into_any(),
    })
}

fn row_dict<'py>(
    py: Python<'py>,
    r: &StudyRow,
    config: &StudyConfig,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("image", &r.image)?;
    d.set_item("generator", r.generator.name())?;
    d.set_item("point", r.point)?;
    for (a, v) in config.sweep.axes.iter().zip(&r.swept) {
        d.set_item(a.key.name, value_py(py, v)?)?;
    }
    d.set_item("centroidal_steps", r.centroidal_steps)?;
    d.set_item("sites", r.sites)?;
    d.set_item("cells", r.cells)?;
    d.set_item("q_all", r.q_all)?;
    d.set_item("interior_q_all", r.interior_q_all)?;
    d.set_item("min", r.min)?;
    d.set_item("max", r.max)?;
    d.set_item("std_dev", r.std_dev)?;
    d.set_item("energy", r.energy)?;
    d.set_item("lloyd_steps_energy", r.energy_steps.clone())?;
    d.set_item("histogram", r.histogram.clone())?;
    d.set_item("note", r.note.clone())?;
    d.set_item("error", r.error.as_ref().map(|e| e.message().to_string()))?;
    d.set_item("error_kind", r.error.as_ref().map(|e| e.kind().name()))?;
    Ok(d)
}

fn rows_list<'py>(
    py: Python<'py>,
    rows: &[StudyRow],
    config: &StudyConfig,
) -> PyResult<Bound<'py, PyList>> {
    let l = PyList::empty(py);
    for r in rows {
        l.append(row_dict(py, r, config)?)?;
    }
    Ok(l)
}

/// Rows of an image that could not be studied: every generator, sweep point and Lloyd count,
/// with the error (as `vq study` writes them).
fn error_rows(config: &StudyConfig, name: &str, e: &Error) -> Vec<StudyRow> {
    let mut rows = voronoi_quality::study::failed_rows(config, &config.generators, e);
    for r in &mut rows {
        r.image = name.to_string();
    }
    rows
}

fn run_study(
    image: &GrayView<'_>,
    config: &StudyConfig,
    name: &str,
) -> voronoi_quality::Result<Vec<StudyRow>> {
    Ok(study_config(image, config)?
        .into_iter()
        .map(|st| {
            let mut r = st.row;
            r.image = name.to_string();
            r
        })
        .collect())
}

/// The study of one image array: a list of row dicts.
#[pyfunction]
#[pyo3(signature = (image, generators = None, params = Vec::new(), sweep = Vec::new(), centroidal = None, name = String::new(), rgb = false))]
#[allow(clippy::too_many_arguments)]
fn study<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    generators: Option<Vec<String>>,
    params: Vec<(String, String)>,
    sweep: Vec<(String, String)>,
    centroidal: Option<String>,
    name: String,
    rgb: bool,
) -> PyResult<Bound<'py, PyList>> {
    let config = make_config(generators, params, sweep, centroidal).py()?;
    let rows = on_image(py, image, rgb, |v| run_study(v, &config, &name))?;
    rows_list(py, &rows, &config)
}

/// The study of one image file, read with the library's loader. A file that cannot be read or
/// studied gives rows with the error (never an exception); a bad configuration raises.
#[pyfunction]
#[pyo3(signature = (path, generators = None, params = Vec::new(), sweep = Vec::new(), centroidal = None, name = None))]
fn study_path<'py>(
    py: Python<'py>,
    path: std::path::PathBuf,
    generators: Option<Vec<String>>,
    params: Vec<(String, String)>,
    sweep: Vec<(String, String)>,
    centroidal: Option<String>,
    name: Option<String>,
) -> PyResult<Bound<'py, PyList>> {
    let config = make_config(generators, params, sweep, centroidal).py()?;
    let name = name.unwrap_or_else(|| path.display().to_string());
    let rows = py.allow_threads(|| {
        match GrayImage::load(&path).and_then(|img| run_study(&img.view(), &config, &name)) {
            Ok(rows) => rows,
            Err(e) => error_rows(&config, &name, &e),
        }
    });
    rows_list(py, &rows, &config)
}

#[allow(clippy::type_complexity)]
/// Checks a study configuration; returns (generator names, swept parameter names, Lloyd
/// counts, sweep points).
#[pyfunction]
#[pyo3(signature = (generators = None, params = Vec::new(), sweep = Vec::new(), centroidal = None))]
fn check_config(
    generators: Option<Vec<String>>,
    params: Vec<(String, String)>,
    sweep: Vec<(String, String)>,
    centroidal: Option<String>,
) -> PyResult<(Vec<&'static str>, Vec<&'static str>, Vec<usize>, usize)> {
    let c = make_config(generators, params, sweep, centroidal).py()?;
    Ok((
        c.generators.iter().map(|g| g.name()).collect(),
        c.sweep.axes.iter().map(|a| a.key.name).collect(),
        c.params.lloyd.counts(),
        c.sweep.len(),
    ))
}

/// Every study parameter: a list of dicts with name, default, accepts, doc.
#[pyfunction]
fn default_params(py: Python<'_>) -> PyResult<Bound<'_, PyList>> {
    let l = PyList::empty(py);
    for k in PARAMS {
        let d = PyDict::new(py);
        d.set_item("name", k.name)?;
        d.set_item("default", value_py(py, &k.default_value())?)?;
        d.set_item("accepts", k.kind.to_string())?;
        d.set_item("doc", k.doc)?;
        l.append(d)?;
    }
    Ok(l)
}

/// The generator names (every one, and the paper's four).
#[pyfunction]
fn generator_names() -> (Vec<&'static str>, Vec<&'static str>) {
    (
        Generator::ALL.iter().map(|g| g.name()).collect(),
        Generator::PAPER.iter().map(|g| g.name()).collect(),
    )
}

/// The library version.
#[pyfunction]
fn version() -> &'static str {
    voronoi_quality::version()
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyTessellation>()?;
    m.add_class::<PyDensity>()?;
    m.add_function(wrap_pyfunction!(_reads_in_place, m)?)?;
    m.add_function(wrap_pyfunction!(to_gray, m)?)?;
    m.add_function(wrap_pyfunction!(load_image, m)?)?;
    m.add_function(wrap_pyfunction!(tessellate, m)?)?;
    m.add_function(wrap_pyfunction!(good_features_to_track, m)?)?;
    m.add_function(wrap_pyfunction!(corner_harris, m)?)?;
    m.add_function(wrap_pyfunction!(corner_min_eigen_val, m)?)?;
    m.add_function(wrap_pyfunction!(harris_maxima, m)?)?;
    m.add_function(wrap_pyfunction!(canny, m)?)?;
    m.add_function(wrap_pyfunction!(canny_sites, m)?)?;
    m.add_function(wrap_pyfunction!(detect_keypoints, m)?)?;
    m.add_function(wrap_pyfunction!(keypoint_sites, m)?)?;
    m.add_function(wrap_pyfunction!(modal_sites, m)?)?;
    m.add_function(wrap_pyfunction!(extrema_sites, m)?)?;
    m.add_function(wrap_pyfunction!(dominant_sites, m)?)?;
    m.add_function(wrap_pyfunction!(modal_intensity, m)?)?;
    m.add_function(wrap_pyfunction!(uniform_random, m)?)?;
    m.add_function(wrap_pyfunction!(square_grid, m)?)?;
    m.add_function(wrap_pyfunction!(hexagonal_lattice, m)?)?;
    m.add_function(wrap_pyfunction!(jittered_grid, m)?)?;
    m.add_function(wrap_pyfunction!(poisson_disk, m)?)?;
    m.add_function(wrap_pyfunction!(set_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(lloyd, m)?)?;
    m.add_function(wrap_pyfunction!(centroid_sites, m)?)?;
    m.add_function(wrap_pyfunction!(energy, m)?)?;
    m.add_function(wrap_pyfunction!(cell_moments, m)?)?;
    m.add_function(wrap_pyfunction!(ssim, m)?)?;
    m.add_function(wrap_pyfunction!(study, m)?)?;
    m.add_function(wrap_pyfunction!(study_path, m)?)?;
    m.add_function(wrap_pyfunction!(check_config, m)?)?;
    m.add_function(wrap_pyfunction!(default_params, m)?)?;
    m.add_function(wrap_pyfunction!(generator_names, m)?)?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    Ok(())
}
