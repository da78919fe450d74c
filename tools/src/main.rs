//! `package-fmu`: builds the release cdylib and writes dist/<Model>.fmu.

use clap::Parser;
use fmu_tools::{build_release_of, package_model, BinarySpec, FmuModel, MODELS};
use std::path::PathBuf;
use std::process::ExitCode;

/// Build an FMU of this project (FMI 2.0: Co-Simulation, and Model Exchange where the model declares it) and zip it.
///
/// Builds `cargo build --release --locked -p <crate>` for this host (unless
/// --no-build), then writes modelDescription.xml, the binaries and
/// documentation/index.html into the .fmu. Every binary must carry the GUID
/// of the generated modelDescription.xml; on linux64 the built library must
/// export exactly the FMI 2.0 functions of its interfaces (checked with nm).
#[derive(Parser, Debug)]
#[command(name = "package-fmu", version)]
struct Args {
    /// The model: TrackedVehicle (crate tracked_vehicle) or Feedthrough
    /// (crate feedthrough, the trivial FMU built from the same FMI layer).
    #[arg(long, default_value = "TrackedVehicle")]
    model: String,
    /// Output .fmu (written atomically); default dist/<model>.fmu.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Add a binary built elsewhere: PLATFORM=PATH with PLATFORM one of
    /// win64, darwin64, linux64. Repeatable; one binary per platform (without
    /// --no-build the host platform is the freshly built one).
    #[arg(long = "binary", value_name = "PLATFORM=PATH")]
    binaries: Vec<BinarySpec>,
    /// Do not build; package only the --binary files.
    #[arg(long)]
    no_build: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let Some(model) = FmuModel::by_name(&args.model) else {
        let known: Vec<&str> = MODELS.iter().map(|m| m.info.model_identifier).collect();
        eprintln!("package-fmu: error: unknown model {:?} (known: {})", args.model, known.join(", "));
        return ExitCode::FAILURE;
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("dist/{}.fmu", model.info.model_identifier)));
    let mut binaries = Vec::new();
    if !args.no_build {
        match build_release_of(model) {
            Ok(b) => binaries.push(b),
            Err(e) => {
                eprintln!("package-fmu: error: {e}");
                return ExitCode::FAILURE;
            }
        }
    }
    binaries.extend(args.binaries);
    match package_model(model, &out, &binaries) {
        Ok(entries) => {
            println!("package-fmu: wrote {} (GUID {})", out.display(), model.guid());
            for (name, size) in entries {
                println!("  {size:>10}  {name}");
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("package-fmu: error: {e}");
            ExitCode::FAILURE
        }
    }
}
