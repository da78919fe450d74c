//! A minimal FMI 2.0 Co-Simulation importer for the benchmarks that load the
//! packaged FMUs as an importer does: the linux64 binary is unzipped from
//! `dist/<Model>.fmu` (or the file an environment variable names) and opened
//! with `dlopen`; the GUID is read from the packaged modelDescription.xml.
//! Shared by `c_api.rs` and `lateral_cost.rs` (`#[path]` module).

#![allow(dead_code)]

use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::io::Read;
use std::path::{Path, PathBuf};

pub type Component = *mut c_void;
pub type Status = c_int;
pub const OK: Status = 0;

#[repr(C)]
pub struct Callbacks {
    logger: *const c_void,
    allocate_memory: *const c_void,
    free_memory: *const c_void,
    step_finished: *const c_void,
    component_environment: *mut c_void,
}

/// A no-op logger with the five fixed parameters (never called: logging is
/// off and every call succeeds).
unsafe extern "C" fn noop_logger(_: *mut c_void, _: *const c_char, _: Status, _: *const c_char, _: *const c_char) {}

pub fn callbacks() -> Callbacks {
    Callbacks {
        logger: noop_logger as *const c_void,
        allocate_memory: std::ptr::null(),
        free_memory: std::ptr::null(),
        step_finished: std::ptr::null(),
        component_environment: std::ptr::null_mut(),
    }
}

#[cfg(target_os = "linux")]
#[link(name = "dl")]
extern "C" {
    fn dlopen(filename: *const c_char, flags: c_int) -> *mut c_void;
    fn dlsym(handle: *mut c_void, symbol: *const c_char) -> *mut c_void;
    fn dlerror() -> *const c_char;
}
const RTLD_NOW: c_int = 2;

pub type Instantiate = unsafe extern "C" fn(
    *const c_char,
    c_int,
    *const c_char,
    *const c_char,
    *const Callbacks,
    c_int,
    c_int,
) -> Component;
pub type Setup = unsafe extern "C" fn(Component, c_int, f64, f64, c_int, f64) -> Status;
pub type Simple = unsafe extern "C" fn(Component) -> Status;
pub type Free = unsafe extern "C" fn(Component);
pub type GetReal = unsafe extern "C" fn(Component, *const u32, usize, *mut f64) -> Status;
pub type SetReal = unsafe extern "C" fn(Component, *const u32, usize, *const f64) -> Status;
pub type SetInteger = unsafe extern "C" fn(Component, *const u32, usize, *const c_int) -> Status;
pub type DoStep = unsafe extern "C" fn(Component, f64, f64, c_int) -> Status;

/// The functions of one loaded FMU binary.
pub struct Fmu {
    pub guid: CString,
    pub instantiate: Instantiate,
    pub setup: Setup,
    pub enter_init: Simple,
    pub exit_init: Simple,
    pub reset: Simple,
    pub free: Free,
    pub get_real: GetReal,
    pub set_real: SetReal,
    pub set_integer: SetInteger,
    pub do_step: DoStep,
}

#[cfg(target_os = "linux")]
unsafe fn sym<T: Copy>(lib: *mut c_void, name: &CStr) -> T {
    let p = dlsym(lib, name.as_ptr());
    assert!(!p.is_null(), "{name:?} not exported");
    std::mem::transmute_copy(&p)
}

pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// `$var` if set, else `dist/<file>` of the workspace.
pub fn fmu_path(var: &str, file: &str) -> PathBuf {
    std::env::var_os(var).map(PathBuf::from).unwrap_or_else(|| workspace().join("dist").join(file))
}

/// Unzip the linux64 binary and the GUID of `fmu`, dlopen it (each call
/// its own copy, so two FMUs with the same file name load side by side).
/// `None` if the FMU file does not exist.
#[cfg(target_os = "linux")]
pub fn load(fmu: &Path) -> Option<Fmu> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static LOADED: AtomicUsize = AtomicUsize::new(0);
    let file = std::fs::File::open(fmu).ok()?;
    let mut zip = zip::ZipArchive::new(file).expect("not a zip");
    let mut xml = String::new();
    zip.by_name("modelDescription.xml").unwrap().read_to_string(&mut xml).unwrap();
    let at = xml.find("guid=\"").unwrap() + 6;
    let guid = &xml[at..at + xml[at..].find('"').unwrap()];
    let name = (0..zip.len())
        .map(|i| zip.by_index(i).unwrap().name().unwrap().to_string())
        .find(|n| n.starts_with("binaries/linux64/") && n.ends_with(".so"))
        .expect("no linux64 binary");
    let mut bytes = Vec::new();
    zip.by_name(&name).unwrap().read_to_end(&mut bytes).unwrap();
    let k = LOADED.fetch_add(1, Ordering::Relaxed);
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("fmu-{}-{k}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let so = dir.join(Path::new(&name).file_name().unwrap());
    std::fs::write(&so, bytes).unwrap();
    let path = CString::new(so.to_str().unwrap()).unwrap();
    unsafe {
        let lib = dlopen(path.as_ptr(), RTLD_NOW);
        assert!(!lib.is_null(), "dlopen: {:?}", CStr::from_ptr(dlerror()));
        Some(Fmu {
            guid: CString::new(guid).unwrap(),
            instantiate: sym(lib, c"fmi2Instantiate"),
            setup: sym(lib, c"fmi2SetupExperiment"),
            enter_init: sym(lib, c"fmi2EnterInitializationMode"),
            exit_init: sym(lib, c"fmi2ExitInitializationMode"),
            reset: sym(lib, c"fmi2Reset"),
            free: sym(lib, c"fmi2FreeInstance"),
            get_real: sym(lib, c"fmi2GetReal"),
            set_real: sym(lib, c"fmi2SetReal"),
            set_integer: sym(lib, c"fmi2SetInteger"),
            do_step: sym(lib, c"fmi2DoStep"),
        })
    }
}

/// A Co-Simulation instance of `fmu` (logging off), not yet set up.
pub unsafe fn instantiate(fmu: &Fmu, cb: &Callbacks) -> Component {
    let c = (fmu.instantiate)(c"bench".as_ptr(), 1, fmu.guid.as_ptr(), c"file:///tmp".as_ptr(), cb, 0, 0);
    assert!(!c.is_null(), "fmi2Instantiate failed");
    c
}

/// Set up (start time 0, no tolerance, no stop time), set `ints` and
/// `reals`, initialize.
pub unsafe fn initialize(fmu: &Fmu, c: Component, ints: &[(u32, i32)], reals: &[(u32, f64)]) {
    assert_eq!((fmu.setup)(c, 0, 0.0, 0.0, 0, 0.0), OK);
    for &(v, x) in ints {
        assert_eq!((fmu.set_integer)(c, &v, 1, &x), OK);
    }
    for &(v, x) in reals {
        assert_eq!((fmu.set_real)(c, &v, 1, &x), OK);
    }
    assert_eq!((fmu.enter_init)(c), OK);
    assert_eq!((fmu.exit_init)(c), OK);
}

/// An initialized instance of `fmu`; `ints` are set before initialization.
pub unsafe fn instance(fmu: &Fmu, cb: &Callbacks, ints: &[(u32, i32)]) -> Component {
    let c = instantiate(fmu, cb);
    initialize(fmu, c, ints, &[]);
    c
}
