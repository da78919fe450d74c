//! Packaging of this project's FMUs (the TrackedVehicle, and the trivial
//! Feedthrough built from the same FMI layer): the release cdylib, the
//! generated `modelDescription.xml` and `documentation/index.html`, zipped
//! into a `.fmu`. The binary `package-fmu` is a thin command line over this.

pub mod doc;
pub mod fmi3;
pub mod references;

use fmi2_description::xml::ModelDescription;
use fmi2_description::ModelInfo;
use std::fmt;
use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::process::Command;

/// One FMU this packager makes: its description and the crate of its binary.
#[derive(Debug)]
pub struct FmuModel {
    /// The declared model (name, identifier, variables, ...).
    pub info: &'static ModelInfo,
    /// The cargo package (= library name) of the cdylib.
    pub crate_name: &'static str,
    /// The page `documentation/index.html`.
    pub documentation: fn() -> String,
}

/// The TrackedVehicle FMU (crate `tracked_vehicle`).
pub static TRACKED_VEHICLE: FmuModel = FmuModel {
    info: &model_description::tracked_vehicle::INFO,
    crate_name: "tracked_vehicle",
    documentation: doc::index_html,
};

/// The trivial Feedthrough FMU (crate `feedthrough`).
pub static FEEDTHROUGH: FmuModel = FmuModel {
    info: &model_description::feedthrough::INFO,
    crate_name: "feedthrough",
    documentation: feedthrough_documentation,
};

fn feedthrough_documentation() -> String {
    doc::generic_index_html(FEEDTHROUGH.info)
}

/// Every model, for `--model`.
pub static MODELS: [&FmuModel; 2] = [&TRACKED_VEHICLE, &FEEDTHROUGH];

impl FmuModel {
    /// The model of a model identifier.
    pub fn by_name(name: &str) -> Option<&'static FmuModel> {
        MODELS.iter().copied().find(|m| m.info.model_identifier == name)
    }

    pub fn description(&self) -> ModelDescription {
        ModelDescription::new(self.info)
    }

    /// The GUID (UUID v5 of the XML), also compiled into the binary.
    pub fn guid(&self) -> String {
        self.description().guid()
    }

    /// The complete modelDescription.xml.
    pub fn xml(&self) -> String {
        self.description().xml()
    }
}

/// The TrackedVehicle's GUID.
pub fn guid() -> String {
    TRACKED_VEHICLE.guid()
}

/// The TrackedVehicle's modelDescription.xml.
pub fn model_description_xml() -> String {
    TRACKED_VEHICLE.xml()
}

/// An FMI 2.0 platform folder under `binaries/`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Platform {
    Win64,
    Darwin64,
    Linux64,
}

impl Platform {
    pub const ALL: [Platform; 3] = [Platform::Win64, Platform::Darwin64, Platform::Linux64];

    /// Folder name under `binaries/`.
    pub fn folder(self) -> &'static str {
        match self {
            Platform::Win64 => "win64",
            Platform::Darwin64 => "darwin64",
            Platform::Linux64 => "linux64",
        }
    }

    /// Shared-library extension, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            Platform::Win64 => "dll",
            Platform::Darwin64 => "dylib",
            Platform::Linux64 => "so",
        }
    }

    /// File name of the cargo artefact of crate `tracked_vehicle` on this platform.
    pub fn cargo_artifact(self) -> String {
        self.artifact_of(TRACKED_VEHICLE.crate_name)
    }

    /// File name of the cargo artefact of a cdylib crate on this platform.
    pub fn artifact_of(self, crate_name: &str) -> String {
        match self {
            Platform::Win64 => format!("{crate_name}.dll"),
            Platform::Darwin64 => format!("lib{crate_name}.dylib"),
            Platform::Linux64 => format!("lib{crate_name}.so"),
        }
    }

    /// Path of the TrackedVehicle's binary inside the .fmu.
    pub fn entry(self) -> String {
        self.entry_of(TRACKED_VEHICLE.info.model_identifier)
    }

    /// Path of a model's binary inside its .fmu.
    pub fn entry_of(self, model_identifier: &str) -> String {
        format!("binaries/{}/{}.{}", self.folder(), model_identifier, self.extension())
    }

    /// The platform this program was compiled for (= the one `cargo build`
    /// builds for), if it has an FMI 2.0 platform folder.
    pub fn host() -> Option<Platform> {
        if cfg!(target_pointer_width = "64") {
            if cfg!(target_os = "windows") {
                return Some(Platform::Win64);
            }
            if cfg!(target_os = "macos") {
                return Some(Platform::Darwin64);
            }
            if cfg!(target_os = "linux") {
                return Some(Platform::Linux64);
            }
        }
        None
    }
}

impl fmt::Display for Platform {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.folder())
    }
}

impl std::str::FromStr for Platform {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Platform::ALL
            .into_iter()
            .find(|p| p.folder() == s)
            .ok_or_else(|| format!("unknown platform {s:?} (expected win64, darwin64 or linux64)"))
    }
}

/// A `--binary PLATFORM=PATH` argument.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BinarySpec {
    pub platform: Platform,
    pub path: PathBuf,
}

impl std::str::FromStr for BinarySpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (p, path) = s
            .split_once('=')
            .ok_or_else(|| format!("expected PLATFORM=PATH, got {s:?}"))?;
        if path.is_empty() {
            return Err(format!("empty path in {s:?}"));
        }
        Ok(BinarySpec {
            platform: p.parse()?,
            path: PathBuf::from(path),
        })
    }
}

/// Everything that can go wrong while packaging.
#[derive(Debug)]
pub enum Error {
    Io { what: String, source: io::Error },
    Zip(String),
    Build(String),
    GuidMismatch { binary: PathBuf, guid: String },
    Usage(String),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Io { what, source } => write!(f, "{what}: {source}"),
            Error::Zip(m) => write!(f, "zip: {m}"),
            Error::Build(m) => write!(f, "build failed: {m}"),
            Error::GuidMismatch { binary, guid } => write!(
                f,
                "binary {} was built from a different modelDescription (GUID mismatch): \
                 it does not contain {guid}; rebuild it from this source tree",
                binary.display()
            ),
            Error::Usage(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for Error {}

fn io_err(what: impl Into<String>) -> impl FnOnce(io::Error) -> Error {
    let what = what.into();
    move |source| Error::Io { what, source }
}

fn zip_err(e: zip::result::ZipError) -> Error {
    Error::Zip(e.to_string())
}

/// Whether `needle` occurs in `haystack`.
pub fn contains(haystack: &[u8], needle: &[u8]) -> bool {
    !needle.is_empty() && haystack.windows(needle.len()).any(|w| w == needle)
}

/// Reads a binary and checks that it carries `guid` (the FMU crate compiles
/// its GUID into the library; a binary from another table lacks it).
pub fn read_checked_binary(path: &Path, guid: &str) -> Result<Vec<u8>, Error> {
    let bytes = fs::read(path).map_err(io_err(format!("cannot read binary {}", path.display())))?;
    if !contains(&bytes, guid.as_bytes()) {
        return Err(Error::GuidMismatch {
            binary: path.to_path_buf(),
            guid: guid.to_string(),
        });
    }
    Ok(bytes)
}

/// One file of the .fmu.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Entry {
    pub name: String,
    pub bytes: Vec<u8>,
}

/// The TrackedVehicle's entries ([`fmu_entries_of`]).
pub fn fmu_entries(binaries: &[BinarySpec]) -> Result<Vec<Entry>, Error> {
    fmu_entries_of(&TRACKED_VEHICLE, binaries)
}

/// The entries of a model's .fmu, in archive order: modelDescription.xml,
/// the binaries (sorted by platform), documentation/index.html. Every binary
/// is checked for the GUID. Two binaries for one platform are an error.
pub fn fmu_entries_of(model: &FmuModel, binaries: &[BinarySpec]) -> Result<Vec<Entry>, Error> {
    if binaries.is_empty() {
        return Err(Error::Usage(
            "no binary to package (use --binary PLATFORM=PATH or let it build)".into(),
        ));
    }
    let guid = model.guid();
    let mut sorted: Vec<&BinarySpec> = binaries.iter().collect();
    sorted.sort_by_key(|b| b.platform);
    for pair in sorted.windows(2) {
        if pair[0].platform == pair[1].platform {
            return Err(Error::Usage(format!(
                "two binaries for {}: {} and {}",
                pair[0].platform,
                pair[0].path.display(),
                pair[1].path.display()
            )));
        }
    }
    let mut entries = vec![Entry {
        name: "modelDescription.xml".into(),
        bytes: model.xml().into_bytes(),
    }];
    for b in sorted {
        entries.push(Entry {
            name: b.platform.entry_of(model.info.model_identifier),
            bytes: read_checked_binary(&b.path, &guid)?,
        });
    }
    entries.push(Entry {
        name: "documentation/index.html".into(),
        bytes: (model.documentation)().into_bytes(),
    });
    Ok(entries)
}

/// Zips `entries` to `out` atomically: a temporary file next to `out`,
/// renamed over it only once complete, removed on failure.
pub fn write_zip_atomic(out: &Path, entries: &[Entry]) -> Result<(), Error> {
    let dir = match out.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    fs::create_dir_all(&dir).map_err(io_err(format!("cannot create {}", dir.display())))?;
    let file_name = out
        .file_name()
        .ok_or_else(|| Error::Usage(format!("--out {} has no file name", out.display())))?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        file_name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let file =
            fs::File::create(&tmp).map_err(io_err(format!("cannot create {}", tmp.display())))?;
        let mut zip = zip::ZipWriter::new(file);
        for e in entries {
            // Fixed timestamp (1980-01-01): the same inputs give the same .fmu.
            let options = zip::write::SimpleFileOptions::default()
                .compression_method(zip::CompressionMethod::Deflated)
                .last_modified_time(zip::DateTime::default())
                .unix_permissions(if e.name.starts_with("binaries/") {
                    0o755
                } else {
                    0o644
                });
            zip.start_file(e.name.as_str(), options).map_err(zip_err)?;
            zip.write_all(&e.bytes)
                .map_err(io_err(format!("cannot write {}", tmp.display())))?;
        }
        let file = zip.finish().map_err(zip_err)?;
        file.sync_all()
            .map_err(io_err(format!("cannot sync {}", tmp.display())))?;
        drop(file);
        fs::rename(&tmp, out).map_err(io_err(format!(
            "cannot rename {} to {}",
            tmp.display(),
            out.display()
        )))
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Checks and writes the TrackedVehicle's .fmu; returns its entries (name, size).
pub fn package(out: &Path, binaries: &[BinarySpec]) -> Result<Vec<(String, usize)>, Error> {
    package_model(&TRACKED_VEHICLE, out, binaries)
}

/// Checks and writes a model's .fmu; returns its entries (name, size).
pub fn package_model(model: &FmuModel, out: &Path, binaries: &[BinarySpec]) -> Result<Vec<(String, usize)>, Error> {
    package_model_with(model, out, binaries, &[])
}

/// [`package_model`] with more entries after the documentation (the
/// reference results, [`references::entries`]); when they include
/// `documentation/fmi-ls-ref.html`, index.html links to it.
pub fn package_model_with(
    model: &FmuModel,
    out: &Path,
    binaries: &[BinarySpec],
    extra: &[Entry],
) -> Result<Vec<(String, usize)>, Error> {
    let mut entries = fmu_entries_of(model, binaries)?;
    if extra.iter().any(|e| e.name == references::DOCUMENTATION) {
        if let Some(index) = entries.iter_mut().find(|e| e.name == "documentation/index.html") {
            index.bytes = references::link_from_index(&String::from_utf8_lossy(&index.bytes)).into_bytes();
        }
    }
    entries.extend(extra.iter().cloned());
    write_zip_atomic(out, &entries)?;
    Ok(entries
        .into_iter()
        .map(|e| (e.name, e.bytes.len()))
        .collect())
}

/// Every function of the FMI 2.0 Co-Simulation API (common + CS functions).
pub const FMI2_CS_FUNCTIONS: [&str; 34] = [
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
];

/// The functions FMI 2.0 Model Exchange adds to the common ones.
pub const FMI2_ME_FUNCTIONS: [&str; 10] = [
    "fmi2EnterEventMode",
    "fmi2NewDiscreteStates",
    "fmi2EnterContinuousTimeMode",
    "fmi2CompletedIntegratorStep",
    "fmi2SetTime",
    "fmi2SetContinuousStates",
    "fmi2GetDerivatives",
    "fmi2GetEventIndicators",
    "fmi2GetContinuousStates",
    "fmi2GetNominalsOfContinuousStates",
];

/// Checks a Co-Simulation-only library's exported symbols
/// ([`check_exports_of`] without Model Exchange).
pub fn check_exports(exported: &[String]) -> Result<(), String> {
    check_exports_of(exported, false)
}

/// Checks a library's exported (defined, dynamic) symbols: exactly the FMI
/// 2.0 Co-Simulation functions and, with `model_exchange`, the Model
/// Exchange ones; nothing else.
pub fn check_exports_of(exported: &[String], model_exchange: bool) -> Result<(), String> {
    let me: &[&str] = if model_exchange { &FMI2_ME_FUNCTIONS } else { &[] };
    let expected: Vec<&str> = FMI2_CS_FUNCTIONS.iter().chain(me).copied().collect();
    let missing: Vec<&str> = expected
        .iter()
        .copied()
        .filter(|f| !exported.iter().any(|e| e == f))
        .collect();
    let extra: Vec<&str> = exported
        .iter()
        .map(String::as_str)
        .filter(|e| !e.starts_with("fmi2"))
        .collect();
    let undeclared: Vec<&str> = exported
        .iter()
        .map(String::as_str)
        .filter(|e| e.starts_with("fmi2") && !expected.contains(e))
        .collect();
    let mut problems = Vec::new();
    if !missing.is_empty() {
        problems.push(format!("missing FMI functions: {}", missing.join(", ")));
    }
    if !extra.is_empty() {
        problems.push(format!("exports non-FMI symbols: {}", extra.join(", ")));
    }
    if !undeclared.is_empty() {
        problems.push(format!(
            "exports FMI functions of an interface the modelDescription does not declare: {}",
            undeclared.join(", ")
        ));
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(problems.join("; "))
    }
}

/// Names in the output of `nm -D --defined-only` (`ADDR TYPE NAME` lines).
pub fn parse_nm(output: &str) -> Vec<String> {
    output
        .lines()
        .filter_map(|l| {
            let mut parts = l.split_whitespace();
            let (_addr, _ty, name) = (parts.next()?, parts.next()?, parts.next()?);
            // Versioned names print as name@@VERSION.
            Some(name.split('@').next().unwrap_or(name).to_string())
        })
        .collect()
}

/// Exported symbols of an ELF shared library via `nm -D --defined-only`,
/// `None` if `nm` cannot be run.
pub fn elf_exports(path: &Path) -> Option<Result<Vec<String>, String>> {
    let out = Command::new("nm")
        .args(["-D", "--defined-only"])
        .arg(path)
        .output()
        .ok()?;
    if !out.status.success() {
        return Some(Err(format!(
            "nm failed on {}: {}",
            path.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    Some(Ok(parse_nm(&String::from_utf8_lossy(&out.stdout))))
}

/// The workspace root (this crate lives in `<root>/tools`).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tools/ has a parent")
        .to_path_buf()
}

/// Cargo's target directory: `$CARGO_TARGET_DIR` (relative to the current
/// directory, as cargo reads it) or `<root>/target`.
pub fn target_dir(root: &Path) -> PathBuf {
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(d) if !d.is_empty() => {
            let d = PathBuf::from(d);
            if d.is_absolute() {
                d
            } else {
                std::env::current_dir().map(|c| c.join(&d)).unwrap_or(d)
            }
        }
        _ => root.join("target"),
    }
}

/// [`build_release_of`] the TrackedVehicle.
pub fn build_release() -> Result<BinarySpec, Error> {
    build_release_of(&TRACKED_VEHICLE)
}

/// Runs `$CARGO build --release --locked -p <crate>` in the workspace root
/// and returns the host binary spec.
pub fn build_release_of(model: &FmuModel) -> Result<BinarySpec, Error> {
    let platform = Platform::host().ok_or_else(|| {
        Error::Build("this host has no FMI 2.0 platform folder (win64, darwin64, linux64)".into())
    })?;
    let root = workspace_root();
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut cmd = Command::new(&cargo);
    cmd.args(["build", "--release", "--locked", "-p", model.crate_name])
        .current_dir(&root);
    eprintln!("package-fmu: running {:?} in {}", cmd, root.display());
    let status = cmd
        .status()
        .map_err(|e| Error::Build(format!("cannot run {}: {e}", Path::new(&cargo).display())))?;
    if !status.success() {
        return Err(Error::Build(format!("cargo build exited with {status}")));
    }
    let path = target_dir(&root)
        .join("release")
        .join(platform.artifact_of(model.crate_name));
    if !path.is_file() {
        return Err(Error::Build(format!(
            "cargo build succeeded but {} is missing",
            path.display()
        )));
    }
    if platform == Platform::Linux64 {
        match elf_exports(&path) {
            None => eprintln!("package-fmu: warning: nm not found, exported symbols not checked"),
            Some(Err(e)) => return Err(Error::Build(e)),
            Some(Ok(symbols)) => check_exports_of(&symbols, model.info.model_exchange.is_some())
                .map_err(|e| Error::Build(format!("{}: {e}", path.display())))?,
        }
    }
    Ok(BinarySpec { platform, path })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all() -> Vec<String> {
        FMI2_CS_FUNCTIONS.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn exports_exactly_the_fmi_functions_pass() {
        assert_eq!(check_exports(&all()), Ok(()));
    }

    #[test]
    fn missing_or_extra_exports_fail() {
        let mut v = all();
        v.retain(|s| s != "fmi2DoStep");
        let e = check_exports(&v).unwrap_err();
        assert!(e.contains("fmi2DoStep") && !e.contains("non-FMI"), "{e}");
        let mut v = all();
        v.push("rust_eh_personality".into());
        let e = check_exports(&v).unwrap_err();
        assert!(
            e.contains("rust_eh_personality") && !e.contains("missing"),
            "{e}"
        );
    }

    #[test]
    fn model_exchange_functions_are_checked_against_the_interfaces() {
        let mut v = all();
        v.extend(FMI2_ME_FUNCTIONS.iter().map(|s| s.to_string()));
        assert_eq!(check_exports_of(&v, true), Ok(()));
        let e = check_exports(&v).unwrap_err();
        assert!(e.contains("does not declare") && e.contains("fmi2GetDerivatives"), "{e}");
        let e = check_exports_of(&all(), true).unwrap_err();
        assert!(e.contains("missing") && e.contains("fmi2NewDiscreteStates"), "{e}");
    }

    #[test]
    fn nm_output_is_parsed() {
        let out = "00000000000118f0 T fmi2GetVersion\n0000000000011900 T fmi2Instantiate@@V1\n\n";
        assert_eq!(parse_nm(out), ["fmi2GetVersion", "fmi2Instantiate"]);
    }

    #[test]
    fn nm_reads_a_real_library() {
        // The test binary's own dependencies include libc; any ELF .so will do.
        let Some(lib) = [
            "/lib/x86_64-linux-gnu/libc.so.6",
            "/usr/lib/x86_64-linux-gnu/libc.so.6",
        ]
        .into_iter()
        .map(Path::new)
        .find(|p| p.is_file()) else {
            eprintln!("no libc.so.6 found; skipped");
            return;
        };
        match elf_exports(lib) {
            None => eprintln!("nm not available; skipped"),
            Some(r) => {
                let syms = r.unwrap();
                assert!(
                    syms.iter().any(|s| s == "malloc"),
                    "{:?}",
                    &syms[..syms.len().min(10)]
                );
                assert!(check_exports(&syms).is_err());
            }
        }
    }
}
