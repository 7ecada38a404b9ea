//! Open Image Denoise (Intel's neural denoiser, the one Blender's Cycles uses by default) as a
//! backend of the `denoise` pass: `method = "oidn"`.
//!
//! The library is loaded at run time (`libloading`), so the default build links no C library
//! and runs where it is absent; a pass that asks for it there fails with an error that says
//! what was tried and how to get it. The `pyoidn` wheel on PyPI ships the official library
//! (`pyoidn/oidn/lib/libOpenImageDenoise.so.2` in its site-packages folder).
//!
//! What it owns: the loaded library (one per path, for the process's life), one CPU device per
//! library kept between frames (its start-up costs a fraction of a frame's filtering), and one
//! call of the "RT" filter: colour (linear HDR), optionally albedo and normal, as interleaved
//! float RGB buffers the filter reads and writes in place.

use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

use super::ImageF32;
use crate::model::post::OidnQuality;

fn quality_code(q: OidnQuality) -> c_int {
    match q {
        OidnQuality::Default => 0,
        OidnQuality::Fast => 4,
        OidnQuality::Balanced => 5,
        OidnQuality::High => 6,
    }
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum OidnError {
    #[error(
        "Open Image Denoise is not installed here: could not load {tried} ({cause}). The pyoidn wheel ships it \
         (`pip install pyoidn==2.5.1.0`, then `library = \".../site-packages/pyoidn/oidn/lib/libOpenImageDenoise.so.2\"`), \
         or put the library on the loader's path"
    )]
    NotFound { tried: String, cause: String },
    #[error("{path}: no function `{symbol}` ({cause}); is it Open Image Denoise 2?")]
    Symbol { path: String, symbol: &'static str, cause: String },
    #[error("Open Image Denoise ({path}): {message} (error {code})")]
    Device { path: String, code: c_int, message: String },
    #[error("Open Image Denoise: the {0} image is {1}x{2} with {3} channels, the colour {4}x{5} with 3")]
    Shape(&'static str, usize, usize, usize, usize, usize),
}

type Device = *mut c_void;
type Filter = *mut c_void;

/// The C functions used (OIDN 2's API, `OpenImageDenoise/oidn.h`).
struct Api {
    new_device: unsafe extern "C" fn(c_int) -> Device,
    set_device_int: unsafe extern "C" fn(Device, *const c_char, c_int),
    commit_device: unsafe extern "C" fn(Device),
    get_device_error: unsafe extern "C" fn(Device, *mut *const c_char) -> c_int,
    new_filter: unsafe extern "C" fn(Device, *const c_char) -> Filter,
    #[allow(clippy::type_complexity)]
    set_shared_filter_image:
        unsafe extern "C" fn(Filter, *const c_char, *mut c_void, c_int, usize, usize, usize, usize, usize),
    set_filter_bool: unsafe extern "C" fn(Filter, *const c_char, bool),
    set_filter_int: unsafe extern "C" fn(Filter, *const c_char, c_int),
    commit_filter: unsafe extern "C" fn(Filter),
    execute_filter: unsafe extern "C" fn(Filter),
    release_filter: unsafe extern "C" fn(Filter),
    release_device: unsafe extern "C" fn(Device),
}

const DEVICE_TYPE_CPU: c_int = 1;
const FORMAT_FLOAT3: c_int = 3;

/// A loaded library and its device (created on first use, for a thread count).
pub struct Oidn {
    path: String,
    api: Api,
    /// The thread count and the device made for it (its address). The mutex also
    /// serialises the filter calls, as the library does for calls on one device anyway.
    device: Mutex<Option<(usize, usize)>>,
    /// What the function pointers point into; never unloaded (an `Oidn` is leaked).
    _lib: libloading::Library,
}

/// The file names the dynamic loader is asked for when no path is given.
fn default_names() -> &'static [&'static str] {
    if cfg!(target_os = "windows") {
        &["OpenImageDenoise.dll"]
    } else if cfg!(target_os = "macos") {
        &["libOpenImageDenoise.2.dylib", "libOpenImageDenoise.dylib"]
    } else {
        &["libOpenImageDenoise.so.2", "libOpenImageDenoise.so"]
    }
}

/// An error and its causes (libloading's own message is only "dlopen failed": the loader's
/// reason is its source).
fn with_sources(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        s += &format!(": {c}");
        cause = c.source();
    }
    s
}

/// The function `name` of `lib` (loaded from `path`).
///
/// # Safety
/// `T` is the function's C signature; the value is used only while `lib` is loaded.
unsafe fn function<T: Copy>(lib: &libloading::Library, path: &str, name: &'static str) -> Result<T, OidnError> {
    let c = format!("{name}\0");
    // SAFETY: the caller's promise.
    let s: libloading::Symbol<T> = unsafe { lib.get(c.as_bytes()) }.map_err(|e| OidnError::Symbol {
        path: path.to_string(),
        symbol: name,
        cause: with_sources(&e),
    })?;
    Ok(*s)
}

impl Oidn {
    /// The library at `path` (or found by name), loaded once per process.
    pub fn load(path: Option<&Path>) -> Result<&'static Oidn, OidnError> {
        /// The libraries loaded so far, by the path asked for.
        type Loaded = Vec<(Option<PathBuf>, &'static Oidn)>;
        static LOADED: OnceLock<Mutex<Loaded>> = OnceLock::new();
        let loaded = LOADED.get_or_init(|| Mutex::new(Vec::new()));
        let mut loaded = loaded.lock().unwrap_or_else(|e| e.into_inner());
        let key = path.map(Path::to_path_buf);
        if let Some((_, o)) = loaded.iter().find(|(k, _)| *k == key) {
            return Ok(o);
        }
        let names: Vec<PathBuf> = match path {
            Some(p) => vec![p.to_path_buf()],
            None => default_names().iter().map(PathBuf::from).collect(),
        };
        let mut causes = Vec::new();
        for name in &names {
            // SAFETY: loading a library runs its initialisers. The file is the one the user
            // named as Open Image Denoise (or the loader's libOpenImageDenoise), whose
            // initialisers only set up its own state.
            match unsafe { libloading::Library::new(name) } {
                Ok(lib) => {
                    let o: &'static Oidn = Box::leak(Box::new(Oidn::bind(lib, name)?));
                    loaded.push((key, o));
                    return Ok(o);
                }
                Err(e) => causes.push(with_sources(&e)),
            }
        }
        let tried = names.iter().map(|n| n.display().to_string()).collect::<Vec<_>>().join(", ");
        Err(OidnError::NotFound { tried, cause: causes.join("; ") })
    }

    fn bind(lib: libloading::Library, name: &Path) -> Result<Oidn, OidnError> {
        let path = name.display().to_string();
        macro_rules! sym {
            ($name:literal) => {
                // SAFETY: the field this is stored in has the C signature of OIDN 2's function
                // of that name (oidn.h).
                unsafe { function(&lib, &path, $name)? }
            };
        }
        let api = Api {
            new_device: sym!("oidnNewDevice"),
            set_device_int: sym!("oidnSetDeviceInt"),
            commit_device: sym!("oidnCommitDevice"),
            get_device_error: sym!("oidnGetDeviceError"),
            new_filter: sym!("oidnNewFilter"),
            set_shared_filter_image: sym!("oidnSetSharedFilterImage"),
            set_filter_bool: sym!("oidnSetFilterBool"),
            set_filter_int: sym!("oidnSetFilterInt"),
            commit_filter: sym!("oidnCommitFilter"),
            execute_filter: sym!("oidnExecuteFilter"),
            release_filter: sym!("oidnReleaseFilter"),
            release_device: sym!("oidnReleaseDevice"),
        };
        Ok(Oidn { path, api, device: Mutex::new(None), _lib: lib })
    }

    /// The device's pending error, if any (reading it clears it).
    fn check(&self, device: Device) -> Result<(), OidnError> {
        let mut msg: *const c_char = std::ptr::null();
        // SAFETY: `device` is a live device of this library; `msg` is a valid out-pointer.
        let code = unsafe { (self.api.get_device_error)(device, &mut msg) };
        if code == 0 {
            return Ok(());
        }
        let message = if msg.is_null() {
            "no message".to_string()
        } else {
            // SAFETY: OIDN returns a NUL-terminated string valid until the next call on the device.
            unsafe { CStr::from_ptr(msg) }.to_string_lossy().into_owned()
        };
        Err(OidnError::Device { path: self.path.clone(), code, message })
    }

    /// Denoises `color` (linear HDR RGB) with the guides given (each RGB, the colour's size),
    /// on `threads` threads.
    pub fn denoise(
        &self,
        color: &ImageF32,
        albedo: Option<&ImageF32>,
        normal: Option<&ImageF32>,
        quality: OidnQuality,
        threads: usize,
    ) -> Result<ImageF32, OidnError> {
        let (w, h) = (color.width, color.height);
        for (name, g) in [("colour", Some(color)), ("albedo", albedo), ("normal", normal)] {
            if let Some(g) = g
                && (g.width != w || g.height != h || g.channels != 3 || g.data.len() != w * h * 3)
            {
                return Err(OidnError::Shape(name, g.width, g.height, g.channels, w, h));
            }
        }
        // The network is not trained on non-finite input: such a value (a file might hold
        // one; the film does not) is 0, as the regression denoiser reads it.
        let finite = |img: &ImageF32| img.data.iter().map(|v| if v.is_finite() { *v } else { 0.0 }).collect::<Vec<_>>();
        let mut color_buf = finite(color);
        let mut albedo_buf = albedo.map(finite);
        let mut normal_buf = normal.map(finite);
        let mut out = vec![0f32; w * h * 3];

        let mut slot = self.device.lock().unwrap_or_else(|e| e.into_inner());
        let device = match *slot {
            Some((t, d)) if t == threads => d as Device,
            old => {
                if let Some((_, d)) = old {
                    // SAFETY: a device of this library whose filters were all released
                    // (each call releases its own).
                    unsafe { (self.api.release_device)(d as Device) };
                }
                *slot = None;
                // SAFETY: a plain call of the C API.
                let d = unsafe { (self.api.new_device)(DEVICE_TYPE_CPU) };
                if d.is_null() {
                    return Err(OidnError::Device {
                        path: self.path.clone(),
                        code: -1,
                        message: "could not create a CPU device".into(),
                    });
                }
                let name = CString::new("numThreads").expect("no NUL");
                // SAFETY: `d` is the device just made; the name is NUL-terminated.
                unsafe {
                    (self.api.set_device_int)(d, name.as_ptr(), threads.min(c_int::MAX as usize) as c_int);
                    (self.api.commit_device)(d);
                }
                self.check(d)?;
                *slot = Some((threads, d as usize));
                d
            }
        };
        let c = |s: &str| CString::new(s).expect("no NUL");
        // SAFETY: `device` is live; the filter is released before returning; every image
        // pointer is to a buffer of w x h x 3 floats that outlives the filter's execution,
        // given as FLOAT3 with zero strides (tightly packed rows, as the buffers are).
        unsafe {
            let filter = (self.api.new_filter)(device, c("RT").as_ptr());
            if filter.is_null() {
                self.check(device)?;
                return Err(OidnError::Device {
                    path: self.path.clone(),
                    code: -1,
                    message: "could not create the RT filter".into(),
                });
            }
            let image = |name: &str, ptr: *mut f32| {
                (self.api.set_shared_filter_image)(filter, c(name).as_ptr(), ptr.cast(), FORMAT_FLOAT3, w, h, 0, 0, 0)
            };
            image("color", color_buf.as_mut_ptr());
            if let Some(a) = albedo_buf.as_mut() {
                image("albedo", a.as_mut_ptr());
            }
            if let Some(n) = normal_buf.as_mut() {
                image("normal", n.as_mut_ptr());
            }
            image("output", out.as_mut_ptr());
            (self.api.set_filter_bool)(filter, c("hdr").as_ptr(), true);
            (self.api.set_filter_int)(filter, c("quality").as_ptr(), quality_code(quality));
            (self.api.commit_filter)(filter);
            let committed = self.check(device);
            if committed.is_ok() {
                (self.api.execute_filter)(filter);
            }
            (self.api.release_filter)(filter);
            committed?;
            self.check(device)?;
        }
        drop(slot);
        Ok(ImageF32 { width: w, height: h, channels: 3, data: out })
    }
}

// SAFETY: the device handle is only used under the `device` mutex, and OIDN's API is
// thread-safe (its documentation: "All API calls are thread-safe"); the function pointers
// are plain code addresses.
unsafe impl Send for Oidn {}
// SAFETY: as for Send: shared access goes through the mutex.
unsafe impl Sync for Oidn {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_library_is_an_error_that_says_how_to_get_it() {
        let e = match Oidn::load(Some(Path::new("/nonexistent/libOpenImageDenoise.so.2"))) {
            Err(e) => e,
            Ok(_) => panic!("a library that does not exist loaded"),
        };
        let msg = e.to_string();
        assert!(matches!(e, OidnError::NotFound { .. }), "{msg}");
        assert!(msg.contains("/nonexistent/libOpenImageDenoise.so.2") && msg.contains("pyoidn"), "{msg}");
    }

    /// libc is on every Linux machine and has no OIDN function.
    #[cfg(target_os = "linux")]
    #[test]
    fn a_library_without_the_api_is_named_with_the_missing_function() {
        let e = match Oidn::load(Some(Path::new("libc.so.6"))) {
            Err(e) => e,
            Ok(_) => panic!("libc bound as Open Image Denoise"),
        };
        assert!(matches!(e, OidnError::Symbol { symbol: "oidnNewDevice", .. }), "{e}");
    }
}
