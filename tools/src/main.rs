//! `package-fmu`: builds the release cdylib and writes dist/<Model>.fmu
//! (FMI 2.0) or, with `--fmi-version 3`, dist/fmi3/<Model>.fmu (FMI 3.0).

use clap::Parser;
use fmu_tools::fmi3::{build_release3, package3, BinarySpec3, TRACKED_VEHICLE_FMI3};
use fmu_tools::{build_release_of, package_model_with, references, BinarySpec, FmuModel, MODELS};
use std::path::PathBuf;
use std::process::ExitCode;

/// Build an FMU of this project (FMI 2.0 or 3.0: Co-Simulation, and Model Exchange where the model declares it) and zip it.
///
/// Builds `cargo build --release --locked -p <crate>` for this host (unless
/// --no-build), then writes modelDescription.xml, the binaries and
/// documentation/index.html into the .fmu. Every binary must carry the GUID
/// (FMI 3.0: the instantiation token) of the generated modelDescription.xml;
/// a Linux library must export exactly the FMI functions of its standard and
/// interfaces (checked with nm).
#[derive(Parser, Debug)]
#[command(name = "package-fmu", version)]
struct Args {
    /// The model: TrackedVehicle (crate tracked_vehicle; FMI 3.0: crate
    /// tracked_vehicle_fmi3) or Feedthrough (crate feedthrough, FMI 2.0 only).
    #[arg(long, default_value = "TrackedVehicle")]
    model: String,
    /// The FMI version of the FMU: 2 (dist/<model>.fmu) or 3 (dist/fmi3/<model>.fmu).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(2..=3))]
    fmi_version: u8,
    /// Output .fmu (written atomically); default dist/<model>.fmu, FMI 3.0 dist/fmi3/<model>.fmu.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Add a binary built elsewhere: PLATFORM=PATH. FMI 2.0 platforms: win64,
    /// darwin64, linux64; FMI 3.0: x86_64-linux, aarch64-linux,
    /// x86_64-windows, x86_64-darwin, aarch64-darwin. Repeatable; one binary
    /// per platform (without --no-build the host platform is the freshly
    /// built one).
    #[arg(long = "binary", value_name = "PLATFORM=PATH")]
    binaries: Vec<String>,
    /// Do not build; package only the --binary files.
    #[arg(long)]
    no_build: bool,
    /// Add the reference results (FMI-LS-REF: the paper's three manoeuvres,
    /// computed now by the model, in extra/org.fmi-standard.fmi-ls-ref/).
    /// TrackedVehicle only.
    #[arg(long)]
    references: bool,
}

fn fail(msg: impl std::fmt::Display) -> ExitCode {
    eprintln!("package-fmu: error: {msg}");
    ExitCode::FAILURE
}

fn report(out: &std::path::Path, id: &str, what: &str, entries: Vec<(String, usize)>) -> ExitCode {
    println!("package-fmu: wrote {} ({what} {id})", out.display());
    for (name, size) in entries {
        println!("  {size:>10}  {name}");
    }
    ExitCode::SUCCESS
}

fn main() -> ExitCode {
    let args = Args::parse();
    let Some(model) = FmuModel::by_name(&args.model) else {
        let known: Vec<&str> = MODELS.iter().map(|m| m.info.model_identifier).collect();
        return fail(format!("unknown model {:?} (known: {})", args.model, known.join(", ")));
    };
    if args.references && model.info.model_identifier != "TrackedVehicle" {
        return fail("--references: only the TrackedVehicle has reference runs");
    }
    let extra = if args.references {
        match references::entries() {
            Ok(e) => e,
            Err(e) => return fail(e),
        }
    } else {
        Vec::new()
    };
    if args.fmi_version == 3 {
        if model.info.model_identifier != TRACKED_VEHICLE_FMI3.info.model_identifier {
            return fail(format!("--fmi-version 3: only the TrackedVehicle has an FMI 3.0 binary (crate {})", TRACKED_VEHICLE_FMI3.crate_name));
        }
        let mut binaries = Vec::new();
        for b in &args.binaries {
            match b.parse::<BinarySpec3>() {
                Ok(s) => binaries.push(s),
                Err(e) => return fail(format!("--binary {b}: {e}")),
            }
        }
        if !args.no_build {
            match build_release3(&TRACKED_VEHICLE_FMI3) {
                Ok(b) => binaries.insert(0, b),
                Err(e) => return fail(e),
            }
        }
        let out = args.out.clone().unwrap_or_else(|| PathBuf::from(format!("dist/fmi3/{}.fmu", model.info.model_identifier)));
        return match package3(&TRACKED_VEHICLE_FMI3, &out, &binaries, &extra) {
            Ok(entries) => report(&out, &TRACKED_VEHICLE_FMI3.instantiation_token(), "FMI 3.0, instantiation token", entries),
            Err(e) => fail(e),
        };
    }
    let mut binaries = Vec::new();
    for b in &args.binaries {
        match b.parse::<BinarySpec>() {
            Ok(s) => binaries.push(s),
            Err(e) => return fail(format!("--binary {b}: {e}")),
        }
    }
    if !args.no_build {
        match build_release_of(model) {
            Ok(b) => binaries.insert(0, b),
            Err(e) => return fail(e),
        }
    }
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from(format!("dist/{}.fmu", model.info.model_identifier)));
    match package_model_with(model, &out, &binaries, &extra) {
        Ok(entries) => report(&out, &model.guid(), "GUID", entries),
        Err(e) => fail(e),
    }
}
