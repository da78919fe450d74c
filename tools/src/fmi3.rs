//! Packaging of the FMI 3.0 FMU: the same layout rules as the FMI 2.0 one
//! (the binaries must carry the XML's identity, here the instantiation
//! token; ELF binaries must export exactly the FMI 3.0 functions), with FMI
//! 3.0's platform names (`binaries/x86_64-linux`, `x86_64-windows`,
//! `aarch64-linux`, ...).

use crate::{read_checked_binary, target_dir, workspace_root, Entry, Error};
use fmi2_description::ModelInfo;
use fmi3::xml::ModelDescription;
use std::fmt;
use std::path::{Path, PathBuf};
use std::process::Command;

/// One FMI 3.0 FMU this packager makes.
#[derive(Debug)]
pub struct Fmu3Model {
    pub info: &'static ModelInfo,
    /// The cargo package (= library name) of the cdylib.
    pub crate_name: &'static str,
    pub documentation: fn() -> String,
}

/// The TrackedVehicle as FMI 3.0 (crate `tracked_vehicle_fmi3`).
pub static TRACKED_VEHICLE_FMI3: Fmu3Model = Fmu3Model {
    info: &model_description::tracked_vehicle::INFO,
    crate_name: "tracked_vehicle_fmi3",
    documentation: crate::doc::index_html_fmi3,
};

impl Fmu3Model {
    pub fn description(&self) -> ModelDescription {
        ModelDescription::new(self.info)
    }

    pub fn instantiation_token(&self) -> String {
        self.description().instantiation_token()
    }

    pub fn xml(&self) -> String {
        self.description().xml()
    }
}

/// An FMI 3.0 platform tuple (folder under `binaries/`, §2.5.1.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Platform3 {
    X86_64Windows,
    X86_64Darwin,
    Aarch64Darwin,
    X86_64Linux,
    Aarch64Linux,
}

impl Platform3 {
    pub const ALL: [Platform3; 5] = [
        Platform3::X86_64Windows,
        Platform3::X86_64Darwin,
        Platform3::Aarch64Darwin,
        Platform3::X86_64Linux,
        Platform3::Aarch64Linux,
    ];

    pub fn folder(self) -> &'static str {
        match self {
            Platform3::X86_64Windows => "x86_64-windows",
            Platform3::X86_64Darwin => "x86_64-darwin",
            Platform3::Aarch64Darwin => "aarch64-darwin",
            Platform3::X86_64Linux => "x86_64-linux",
            Platform3::Aarch64Linux => "aarch64-linux",
        }
    }

    pub fn extension(self) -> &'static str {
        match self {
            Platform3::X86_64Windows => "dll",
            Platform3::X86_64Darwin | Platform3::Aarch64Darwin => "dylib",
            Platform3::X86_64Linux | Platform3::Aarch64Linux => "so",
        }
    }

    pub fn is_elf(self) -> bool {
        matches!(self, Platform3::X86_64Linux | Platform3::Aarch64Linux)
    }

    /// The cargo artefact of a cdylib crate for this platform.
    pub fn artifact_of(self, crate_name: &str) -> String {
        match self.extension() {
            "dll" => format!("{crate_name}.dll"),
            ext => format!("lib{crate_name}.{ext}"),
        }
    }

    /// Path of a model's binary inside its .fmu.
    pub fn entry_of(self, model_identifier: &str) -> String {
        format!("binaries/{}/{}.{}", self.folder(), model_identifier, self.extension())
    }

    /// The platform `cargo build` builds for here, if FMI 3.0 names it.
    pub fn host() -> Option<Platform3> {
        let arm = cfg!(target_arch = "aarch64");
        let x86 = cfg!(target_arch = "x86_64");
        match () {
            _ if x86 && cfg!(target_os = "linux") => Some(Platform3::X86_64Linux),
            _ if arm && cfg!(target_os = "linux") => Some(Platform3::Aarch64Linux),
            _ if x86 && cfg!(target_os = "windows") => Some(Platform3::X86_64Windows),
            _ if x86 && cfg!(target_os = "macos") => Some(Platform3::X86_64Darwin),
            _ if arm && cfg!(target_os = "macos") => Some(Platform3::Aarch64Darwin),
            _ => None,
        }
    }
}

impl fmt::Display for Platform3 {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.folder())
    }
}

impl std::str::FromStr for Platform3 {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Platform3::ALL.into_iter().find(|p| p.folder() == s).ok_or_else(|| {
            let known: Vec<&str> = Platform3::ALL.iter().map(|p| p.folder()).collect();
            format!("unknown platform {s:?} for FMI 3.0 (expected one of {})", known.join(", "))
        })
    }
}

/// A `--binary PLATFORM=PATH` argument of an FMI 3.0 FMU.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BinarySpec3 {
    pub platform: Platform3,
    pub path: PathBuf,
}

impl std::str::FromStr for BinarySpec3 {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (p, path) = s.split_once('=').ok_or_else(|| format!("expected PLATFORM=PATH, got {s:?}"))?;
        if path.is_empty() {
            return Err(format!("empty path in {s:?}"));
        }
        Ok(BinarySpec3 { platform: p.parse()?, path: PathBuf::from(path) })
    }
}

/// The 75 functions of fmi3Functions.h (FMI 3.0.2), in the header's order.
pub const FMI3_FUNCTIONS: [&str; 75] = [
    "fmi3GetVersion",
    "fmi3SetDebugLogging",
    "fmi3InstantiateModelExchange",
    "fmi3InstantiateCoSimulation",
    "fmi3InstantiateScheduledExecution",
    "fmi3FreeInstance",
    "fmi3EnterInitializationMode",
    "fmi3ExitInitializationMode",
    "fmi3EnterEventMode",
    "fmi3Terminate",
    "fmi3Reset",
    "fmi3GetFloat32",
    "fmi3GetFloat64",
    "fmi3GetInt8",
    "fmi3GetUInt8",
    "fmi3GetInt16",
    "fmi3GetUInt16",
    "fmi3GetInt32",
    "fmi3GetUInt32",
    "fmi3GetInt64",
    "fmi3GetUInt64",
    "fmi3GetBoolean",
    "fmi3GetString",
    "fmi3GetBinary",
    "fmi3GetClock",
    "fmi3SetFloat32",
    "fmi3SetFloat64",
    "fmi3SetInt8",
    "fmi3SetUInt8",
    "fmi3SetInt16",
    "fmi3SetUInt16",
    "fmi3SetInt32",
    "fmi3SetUInt32",
    "fmi3SetInt64",
    "fmi3SetUInt64",
    "fmi3SetBoolean",
    "fmi3SetString",
    "fmi3SetBinary",
    "fmi3SetClock",
    "fmi3GetNumberOfVariableDependencies",
    "fmi3GetVariableDependencies",
    "fmi3GetFMUState",
    "fmi3SetFMUState",
    "fmi3FreeFMUState",
    "fmi3SerializedFMUStateSize",
    "fmi3SerializeFMUState",
    "fmi3DeserializeFMUState",
    "fmi3GetDirectionalDerivative",
    "fmi3GetAdjointDerivative",
    "fmi3EnterConfigurationMode",
    "fmi3ExitConfigurationMode",
    "fmi3GetIntervalDecimal",
    "fmi3GetIntervalFraction",
    "fmi3GetShiftDecimal",
    "fmi3GetShiftFraction",
    "fmi3SetIntervalDecimal",
    "fmi3SetIntervalFraction",
    "fmi3SetShiftDecimal",
    "fmi3SetShiftFraction",
    "fmi3EvaluateDiscreteStates",
    "fmi3UpdateDiscreteStates",
    "fmi3EnterContinuousTimeMode",
    "fmi3CompletedIntegratorStep",
    "fmi3SetTime",
    "fmi3SetContinuousStates",
    "fmi3GetContinuousStateDerivatives",
    "fmi3GetEventIndicators",
    "fmi3GetContinuousStates",
    "fmi3GetNominalsOfContinuousStates",
    "fmi3GetNumberOfEventIndicators",
    "fmi3GetNumberOfContinuousStates",
    "fmi3EnterStepMode",
    "fmi3GetOutputDerivatives",
    "fmi3DoStep",
    "fmi3ActivateModelPartition",
];

/// Exactly the FMI 3.0 functions, nothing else (no fmi2* either).
pub fn check_exports3(exported: &[String]) -> Result<(), String> {
    let missing: Vec<&str> = FMI3_FUNCTIONS.iter().copied().filter(|f| !exported.iter().any(|e| e == f)).collect();
    let extra: Vec<&str> = exported.iter().map(String::as_str).filter(|e| !FMI3_FUNCTIONS.contains(e)).collect();
    let mut problems = Vec::new();
    if !missing.is_empty() {
        problems.push(format!("missing FMI 3.0 functions: {}", missing.join(", ")));
    }
    if !extra.is_empty() {
        problems.push(format!("exports symbols that are not FMI 3.0 functions: {}", extra.join(", ")));
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(problems.join("; "))
    }
}

/// The exported symbols of an ELF library: `nm -D --defined-only`, and
/// for a foreign architecture that the host's nm cannot read, the cross
/// nm (`aarch64-linux-gnu-nm`). `None` when no nm could read it.
pub fn elf_exports_any(path: &Path, platform: Platform3) -> Option<Result<Vec<String>, String>> {
    let mut tools = vec!["nm".to_string()];
    if platform == Platform3::Aarch64Linux {
        tools.push("aarch64-linux-gnu-nm".into());
    }
    let mut last = None;
    for tool in tools {
        let Ok(out) = Command::new(&tool).args(["-D", "--defined-only"]).arg(path).output() else {
            continue;
        };
        if out.status.success() {
            return Some(Ok(crate::parse_nm(&String::from_utf8_lossy(&out.stdout))));
        }
        last = Some(Err(format!("{tool} failed on {}: {}", path.display(), String::from_utf8_lossy(&out.stderr).trim())));
    }
    last
}

/// Check the exports of an ELF binary of the FMU (a warning when nm is
/// missing).
pub fn check_elf_binary(b: &BinarySpec3) -> Result<(), Error> {
    if !b.platform.is_elf() {
        return Ok(());
    }
    match elf_exports_any(&b.path, b.platform) {
        None => {
            eprintln!("package-fmu: warning: no nm could read {}, exported symbols not checked", b.path.display());
            Ok(())
        }
        Some(Err(e)) => Err(Error::Build(e)),
        Some(Ok(symbols)) => check_exports3(&symbols).map_err(|e| Error::Build(format!("{}: {e}", b.path.display()))),
    }
}

/// The entries of the FMI 3.0 .fmu, in archive order: modelDescription.xml,
/// the binaries (sorted by platform), documentation/index.html, then
/// `extra` (the reference results, when given). Every binary must carry the
/// instantiation token; two binaries for one platform are an error.
pub fn fmu3_entries(model: &Fmu3Model, binaries: &[BinarySpec3], extra: &[Entry]) -> Result<Vec<Entry>, Error> {
    if binaries.is_empty() {
        return Err(Error::Usage("no binary to package (use --binary PLATFORM=PATH or let it build)".into()));
    }
    let token = model.instantiation_token();
    let mut sorted: Vec<&BinarySpec3> = binaries.iter().collect();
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
    let mut entries = vec![Entry { name: "modelDescription.xml".into(), bytes: model.xml().into_bytes() }];
    for b in sorted {
        let bytes = read_checked_binary(&b.path, &token)?;
        check_elf_binary(b)?;
        entries.push(Entry { name: b.platform.entry_of(model.info.model_identifier), bytes });
    }
    let mut index = (model.documentation)();
    if extra.iter().any(|e| e.name == crate::references::DOCUMENTATION) {
        index = crate::references::link_from_index(&index);
    }
    entries.push(Entry { name: "documentation/index.html".into(), bytes: index.into_bytes() });
    entries.extend(extra.iter().cloned());
    Ok(entries)
}

/// `$CARGO build --release --locked -p <crate>` for this host; the host
/// binary, its exports checked.
pub fn build_release3(model: &Fmu3Model) -> Result<BinarySpec3, Error> {
    let platform = Platform3::host()
        .ok_or_else(|| Error::Build("this host has no FMI 3.0 platform name (x86_64/aarch64 Linux, Windows, macOS)".into()))?;
    let root = workspace_root();
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut cmd = Command::new(&cargo);
    cmd.args(["build", "--release", "--locked", "-p", model.crate_name]).current_dir(&root);
    eprintln!("package-fmu: running {:?} in {}", cmd, root.display());
    let status = cmd.status().map_err(|e| Error::Build(format!("cannot run {}: {e}", Path::new(&cargo).display())))?;
    if !status.success() {
        return Err(Error::Build(format!("cargo build exited with {status}")));
    }
    let path = target_dir(&root).join("release").join(platform.artifact_of(model.crate_name));
    if !path.is_file() {
        return Err(Error::Build(format!("cargo build succeeded but {} is missing", path.display())));
    }
    let b = BinarySpec3 { platform, path };
    check_elf_binary(&b)?;
    Ok(b)
}

/// Checks and writes the FMI 3.0 .fmu; returns its entries (name, size).
pub fn package3(model: &Fmu3Model, out: &Path, binaries: &[BinarySpec3], extra: &[Entry]) -> Result<Vec<(String, usize)>, Error> {
    let entries = fmu3_entries(model, binaries, extra)?;
    crate::write_zip_atomic(out, &entries)?;
    Ok(entries.into_iter().map(|e| (e.name, e.bytes.len())).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_function_list_is_the_headers() {
        let mut v = FMI3_FUNCTIONS.to_vec();
        v.sort_unstable();
        v.dedup();
        assert_eq!(v.len(), 75);
        let all: Vec<String> = FMI3_FUNCTIONS.iter().map(|s| s.to_string()).collect();
        assert_eq!(check_exports3(&all), Ok(()));
        let mut fewer = all.clone();
        fewer.retain(|s| s != "fmi3DoStep");
        assert!(check_exports3(&fewer).unwrap_err().contains("fmi3DoStep"));
        let mut more = all.clone();
        more.push("fmi2DoStep".into());
        assert!(check_exports3(&more).unwrap_err().contains("fmi2DoStep"));
    }

    #[test]
    fn platforms_parse() {
        for p in Platform3::ALL {
            assert_eq!(p.folder().parse::<Platform3>().unwrap(), p);
        }
        assert!("linux64".parse::<Platform3>().unwrap_err().contains("unknown platform"));
        let b: BinarySpec3 = "aarch64-linux=/x/libtracked_vehicle_fmi3.so".parse().unwrap();
        assert_eq!(b.platform, Platform3::Aarch64Linux);
        assert_eq!(Platform3::X86_64Windows.entry_of("TrackedVehicle"), "binaries/x86_64-windows/TrackedVehicle.dll");
        assert_eq!(Platform3::Aarch64Linux.artifact_of("tracked_vehicle_fmi3"), "libtracked_vehicle_fmi3.so");
        assert!("x86_64-linux=".parse::<BinarySpec3>().is_err());
    }
}
