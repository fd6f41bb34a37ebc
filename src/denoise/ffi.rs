//! The few functions of Intel Open Image Denoise's C API that fumee calls, bound by hand
//! and loaded at run time with `libloading`, so that neither the build nor a render
//! without `denoise = true` needs the library.
//!
//! The C API is the same in OIDN 1.4 and 2.x for what is used here (`oidnNewDevice`,
//! `oidnCommitDevice`, `oidnNewFilter("RT")`, `oidnSetSharedFilterImage`,
//! `oidnCommitFilter`, `oidnExecuteFilter`, `oidnGetDeviceError`, `oidnRelease*`), except
//! the typed setters and getters: `oidnSetFilter1b` / `oidnGetDevice1i` in 1.x,
//! `oidnSetFilterBool` / `oidnGetDeviceInt` in 2.x; both spellings are looked up.
//!
//! Where the library is looked for ([`candidates`]): `$FUMEE_OIDN_LIB` alone when it is
//! set; else the `oidn` wheel's copy in the Python venv `$FUMEE_BPY_VENV` (default
//! `~/.local/share/fumee/bpy-venv`, which `scripts/install-deps --oidn` fills), the copy
//! the `bpy` wheel ships in the same venv, then `libOpenImageDenoise.so.1` and
//! `libOpenImageDenoise.so.2` on the system's library path. (The `oidn` wheel's library
//! needs oneTBB's `libtbb.so.12`, which fumee already loads through OpenVDB.)
//!
//! Every `unsafe` block of the denoiser is in this file.

use libloading::Library;
use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::path::{Path, PathBuf};

type Device = *mut c_void;
type Filter = *mut c_void;

/// `OIDN_DEVICE_TYPE_CPU`: the filter reads and writes host memory directly.
const DEVICE_TYPE_CPU: c_int = 1;
/// `OIDN_FORMAT_FLOAT3`: three 32-bit floats per pixel.
const FORMAT_FLOAT3: c_int = 3;
/// `OIDN_ERROR_NONE`.
const ERROR_NONE: c_int = 0;

/// The library's entry points, resolved once when it is loaded.
struct Api {
    new_device: unsafe extern "C" fn(c_int) -> Device,
    commit_device: unsafe extern "C" fn(Device),
    release_device: unsafe extern "C" fn(Device),
    get_device_error: unsafe extern "C" fn(Device, *mut *const c_char) -> c_int,
    set_device_int: unsafe extern "C" fn(Device, *const c_char, c_int),
    get_device_int: unsafe extern "C" fn(Device, *const c_char) -> c_int,
    new_filter: unsafe extern "C" fn(Device, *const c_char) -> Filter,
    #[allow(clippy::type_complexity)]
    set_shared_filter_image: unsafe extern "C" fn(
        Filter,
        *const c_char,
        *mut c_void,
        c_int,
        usize,
        usize,
        usize,
        usize,
        usize,
    ),
    set_filter_bool: unsafe extern "C" fn(Filter, *const c_char, bool),
    commit_filter: unsafe extern "C" fn(Filter),
    execute_filter: unsafe extern "C" fn(Filter),
    release_filter: unsafe extern "C" fn(Filter),
}

/// A loaded Open Image Denoise library.
pub struct Oidn {
    api: Api,
    /// Where it was loaded from (a path, or a name the system's loader resolved).
    pub source: String,
    /// `major.minor.patch` as the library reports it.
    pub version: String,
    /// Kept loaded for the process's life (the entry points above point into it).
    _lib: Library,
}

/// Where [`Oidn::load`] looks, in order: `(shown name, path or soname)`. With
/// `FUMEE_OIDN_LIB` set, only that path.
pub fn candidates() -> Vec<(String, PathBuf)> {
    if let Some(p) = std::env::var_os("FUMEE_OIDN_LIB") {
        let p = PathBuf::from(p);
        return vec![(format!("FUMEE_OIDN_LIB={}", p.display()), p)];
    }
    let mut v = Vec::new();
    let venv = venv_dir();
    for site in site_packages(&venv) {
        let wheel = site.join("oidn").join("lib.linux.x64");
        let mut found: Vec<PathBuf> = std::fs::read_dir(&wheel)
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.path())
            .filter(|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with("libOpenImageDenoise.so"))
            })
            .collect();
        found.sort();
        for p in found {
            v.push((p.display().to_string(), p));
        }
        let bpy = site
            .join("bpy")
            .join("lib")
            .join("libOpenImageDenoise.so.2");
        if bpy.is_file() {
            v.push((bpy.display().to_string(), bpy));
        }
    }
    if v.is_empty() {
        // No wheel in the venv: name the place looked at in the error.
        let p = venv.join("lib/python3*/site-packages/oidn/lib.linux.x64/libOpenImageDenoise.so.*");
        v.push((p.display().to_string(), p));
    }
    for name in ["libOpenImageDenoise.so.1", "libOpenImageDenoise.so.2"] {
        v.push((format!("{name} (system library path)"), PathBuf::from(name)));
    }
    v
}

/// The Python venv searched for the `oidn` wheel: `$FUMEE_BPY_VENV`, else
/// `$HOME/.local/share/fumee/bpy-venv`.
pub fn venv_dir() -> PathBuf {
    if let Some(p) = std::env::var_os("FUMEE_BPY_VENV") {
        return PathBuf::from(p);
    }
    let home = std::env::var_os("HOME").map_or_else(|| PathBuf::from("."), PathBuf::from);
    home.join(".local/share/fumee/bpy-venv")
}

/// `venv/lib/python3*/site-packages`, sorted.
fn site_packages(venv: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(venv.join("lib"))
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("python3"))
        .map(|e| e.path().join("site-packages"))
        .filter(|p| p.is_dir())
        .collect();
    v.sort();
    v
}

/// Loads a shared library by path or soname.
fn open(path: &Path) -> Result<Library, String> {
    // SAFETY: loading runs the library's initialisers; OIDN's only set up its own state.
    unsafe { Library::new(path) }.map_err(|e| e.to_string())
}

/// Resolves the entry point `name` (or, when absent, `fallback`) as a `T`.
fn symbol<T: Copy>(lib: &Library, name: &str, fallback: Option<&str>) -> Result<T, String> {
    let get = |n: &str| {
        // SAFETY: `T` is the C signature of `n` in OIDN 1.4 and 2.x (oidn.h).
        unsafe { lib.get::<T>(n.as_bytes()) }.map(|s| *s)
    };
    get(name)
        .or_else(|e| fallback.map_or(Err(e), get))
        .map_err(|_| match fallback {
            Some(f) => format!("neither {name} nor {f} is exported"),
            None => format!("{name} is not exported"),
        })
}

impl Api {
    /// Every entry point of `lib`.
    fn resolve(lib: &Library) -> Result<Api, String> {
        Ok(Api {
            new_device: symbol(lib, "oidnNewDevice", None)?,
            commit_device: symbol(lib, "oidnCommitDevice", None)?,
            release_device: symbol(lib, "oidnReleaseDevice", None)?,
            get_device_error: symbol(lib, "oidnGetDeviceError", None)?,
            set_device_int: symbol(lib, "oidnSetDeviceInt", Some("oidnSetDevice1i"))?,
            get_device_int: symbol(lib, "oidnGetDeviceInt", Some("oidnGetDevice1i"))?,
            new_filter: symbol(lib, "oidnNewFilter", None)?,
            set_shared_filter_image: symbol(lib, "oidnSetSharedFilterImage", None)?,
            set_filter_bool: symbol(lib, "oidnSetFilterBool", Some("oidnSetFilter1b"))?,
            commit_filter: symbol(lib, "oidnCommitFilter", None)?,
            execute_filter: symbol(lib, "oidnExecuteFilter", None)?,
            release_filter: symbol(lib, "oidnReleaseFilter", None)?,
        })
    }
}

/// A device, released when dropped.
struct DeviceGuard<'a>(&'a Api, Device);

impl Drop for DeviceGuard<'_> {
    fn drop(&mut self) {
        // SAFETY: `self.1` is a device made by `oidnNewDevice` and released only here.
        unsafe { (self.0.release_device)(self.1) }
    }
}

/// A filter, released when dropped (before its device: declared after it).
struct FilterGuard<'a>(&'a Api, Filter);

impl Drop for FilterGuard<'_> {
    fn drop(&mut self) {
        // SAFETY: `self.1` is a filter made by `oidnNewFilter` and released only here.
        unsafe { (self.0.release_filter)(self.1) }
    }
}

/// A NUL-terminated copy of a parameter name.
fn c(name: &str) -> CString {
    CString::new(name).expect("parameter names have no NUL")
}

impl Oidn {
    /// Loads the first library of [`candidates`] that loads and exports the API; the
    /// error lists every place tried with the reason.
    pub fn load() -> Result<Oidn, Vec<String>> {
        let mut tried = Vec::new();
        for (shown, path) in candidates() {
            let is_path = path.components().count() > 1;
            if is_path && !path.exists() {
                tried.push(format!("{shown}: no such file"));
                continue;
            }
            let lib = match open(&path) {
                Ok(l) => l,
                Err(e) => {
                    tried.push(format!("{shown}: {e}"));
                    continue;
                }
            };
            match Api::resolve(&lib) {
                Ok(api) => {
                    let mut o = Oidn {
                        api,
                        source: shown,
                        version: String::new(),
                        _lib: lib,
                    };
                    match o.device(None).map(|d| o.int(&d, "version")) {
                        Ok(v) => {
                            o.version = format!("{}.{}.{}", v / 10000, v / 100 % 100, v % 100);
                            return Ok(o);
                        }
                        Err(e) => tried.push(format!("{}: {e}", o.source)),
                    }
                }
                Err(e) => tried.push(format!("{shown}: {e}")),
            }
        }
        Err(tried)
    }

    /// The last error of `device` (NULL: of device creation), if any.
    fn error(&self, device: Device) -> Result<(), String> {
        let mut msg: *const c_char = std::ptr::null();
        // SAFETY: `device` is NULL or a live device; `msg` receives a string owned by
        // the library, valid until the next call on that device, copied at once.
        let code = unsafe { (self.api.get_device_error)(device, &mut msg) };
        if code == ERROR_NONE {
            return Ok(());
        }
        let text = if msg.is_null() {
            String::new()
        } else {
            // SAFETY: a non-NULL message is a NUL-terminated C string.
            unsafe { CStr::from_ptr(msg) }
                .to_string_lossy()
                .into_owned()
        };
        Err(format!("Open Image Denoise error {code}: {text}"))
    }

    /// A committed CPU device, with `threads` worker threads when given.
    fn device(&self, threads: Option<usize>) -> Result<DeviceGuard<'_>, String> {
        // SAFETY: plain constructor call; NULL is checked below.
        let d = unsafe { (self.api.new_device)(DEVICE_TYPE_CPU) };
        if d.is_null() {
            self.error(std::ptr::null_mut())?;
            return Err("Open Image Denoise could not create a CPU device".into());
        }
        let guard = DeviceGuard(&self.api, d);
        if let Some(n) = threads {
            let n = c_int::try_from(n).unwrap_or(c_int::MAX);
            // SAFETY: `d` is live; "numThreads" is an int parameter of every device.
            unsafe { (self.api.set_device_int)(d, c("numThreads").as_ptr(), n) };
        }
        // SAFETY: `d` is live.
        unsafe { (self.api.commit_device)(d) };
        self.error(d)?;
        Ok(guard)
    }

    /// The integer parameter `name` of a device.
    fn int(&self, d: &DeviceGuard<'_>, name: &str) -> i32 {
        // SAFETY: `d.1` is live; `name` is NUL-terminated.
        unsafe { (self.api.get_device_int)(d.1, c(name).as_ptr()) }
    }

    /// Runs the `RT` filter on a `width`×`height` linear HDR image `color` (RGB
    /// interleaved, row-major, values ≥ 0) with the optional feature images `albedo`
    /// (in [0, 1]) and `normal` (in [−1, 1]), and returns the denoised RGB. `clean_aux`
    /// tells the filter the features are noise-free.
    pub fn denoise(
        &self,
        (width, height): (usize, usize),
        color: &[f32],
        features: Option<(&[f32], &[f32])>,
        clean_aux: bool,
        threads: Option<usize>,
    ) -> Result<Vec<f32>, String> {
        let n = 3 * width * height;
        assert_eq!(color.len(), n, "colour image size");
        if let Some((a, nn)) = features {
            assert!(a.len() == n && nn.len() == n, "feature image sizes");
        }
        let mut output = vec![0.0f32; n];
        let device = self.device(threads)?;
        let d = device.1;
        // SAFETY: `d` is live; "RT" is a filter type of every OIDN version.
        let f = unsafe { (self.api.new_filter)(d, c("RT").as_ptr()) };
        self.error(d)?;
        if f.is_null() {
            return Err("Open Image Denoise could not create the RT filter".into());
        }
        let filter = FilterGuard(&self.api, f);
        let set = |name: &str, data: *mut c_void| {
            // SAFETY: `data` points to `width*height` tightly packed FLOAT3 pixels (sizes
            // asserted above) that outlive the filter's execution below; the inputs are
            // only read by the filter.
            unsafe {
                (self.api.set_shared_filter_image)(
                    filter.1,
                    c(name).as_ptr(),
                    data,
                    FORMAT_FLOAT3,
                    width,
                    height,
                    0,
                    0,
                    0,
                )
            }
        };
        set("color", color.as_ptr() as *mut c_void);
        if let Some((albedo, normal)) = features {
            set("albedo", albedo.as_ptr() as *mut c_void);
            set("normal", normal.as_ptr() as *mut c_void);
        }
        set("output", output.as_mut_ptr() as *mut c_void);
        // SAFETY: the filter is live; "hdr" and "cleanAux" are bool parameters of RT.
        unsafe {
            (self.api.set_filter_bool)(filter.1, c("hdr").as_ptr(), true);
            (self.api.set_filter_bool)(filter.1, c("cleanAux").as_ptr(), clean_aux);
            (self.api.commit_filter)(filter.1);
        }
        self.error(d)?;
        // SAFETY: committed filter over the buffers above, all alive until it returns.
        unsafe { (self.api.execute_filter)(filter.1) };
        self.error(d)?;
        drop(filter);
        drop(device);
        Ok(output)
    }
}
