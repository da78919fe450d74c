//! Packaging of the FMI 3.0 FMU with stand-in binaries (files that carry the
//! instantiation token, as a real build does), and the reference results.

use fmu_tools::fmi3::{fmu3_entries, BinarySpec3, Platform3, TRACKED_VEHICLE_FMI3};
use fmu_tools::{references, Error};
use std::fs;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("package3-{name}"));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

/// A stand-in library with the token (or another one). Not an ELF file, so
/// the export check is not run on it.
fn stand_in(dir: &Path, file: &str, with_token: bool) -> PathBuf {
    let mut bytes = b"MZ".to_vec();
    bytes.extend_from_slice(&[0u8; 64]);
    let token = if with_token { TRACKED_VEHICLE_FMI3.instantiation_token() } else { "{not-the-token}".into() };
    bytes.extend_from_slice(token.as_bytes());
    let p = dir.join(file);
    fs::write(&p, bytes).unwrap();
    p
}

fn names(path: &Path) -> Vec<String> {
    let mut z = zip::ZipArchive::new(fs::File::open(path).unwrap()).unwrap();
    (0..z.len()).map(|i| z.by_index(i).unwrap().name().unwrap().to_string()).collect()
}

fn read(path: &Path, name: &str) -> String {
    let mut z = zip::ZipArchive::new(fs::File::open(path).unwrap()).unwrap();
    let mut s = String::new();
    z.by_name(name).unwrap().read_to_string(&mut s).unwrap();
    s
}

#[test]
fn platforms_go_to_their_fmi3_folders_and_the_token_is_checked() {
    let d = scratch("folders");
    let dll = stand_in(&d, "tracked_vehicle_fmi3.dll", true);
    let b = vec![BinarySpec3 { platform: Platform3::X86_64Windows, path: dll.clone() }];
    let e = fmu3_entries(&TRACKED_VEHICLE_FMI3, &b, &[]).unwrap();
    let n: Vec<&str> = e.iter().map(|x| x.name.as_str()).collect();
    assert_eq!(n, ["modelDescription.xml", "binaries/x86_64-windows/TrackedVehicle.dll", "documentation/index.html"]);
    assert!(String::from_utf8_lossy(&e[0].bytes).contains("fmiVersion=\"3.0\""));
    assert!(String::from_utf8_lossy(&e[2].bytes).contains("FMI 3.0 Co-Simulation and Model Exchange"));
    let stale = stand_in(&d, "old.dll", false);
    let b = vec![BinarySpec3 { platform: Platform3::X86_64Windows, path: stale }];
    assert!(matches!(fmu3_entries(&TRACKED_VEHICLE_FMI3, &b, &[]), Err(Error::GuidMismatch { .. })));
    let twice = vec![
        BinarySpec3 { platform: Platform3::X86_64Windows, path: dll.clone() },
        BinarySpec3 { platform: Platform3::X86_64Windows, path: dll },
    ];
    assert!(matches!(fmu3_entries(&TRACKED_VEHICLE_FMI3, &twice, &[]), Err(Error::Usage(_))));
}

#[test]
fn the_cli_writes_the_fmi3_fmu_with_the_references() {
    let d = scratch("cli");
    let dll = stand_in(&d, "tracked_vehicle_fmi3.dll", true);
    let out = d.join("fmi3/TrackedVehicle.fmu");
    let o = Command::new(env!("CARGO_BIN_EXE_package-fmu"))
        .args(["--fmi-version", "3", "--references", "--no-build", "--out"])
        .arg(&out)
        .arg("--binary")
        .arg(format!("x86_64-windows={}", dll.display()))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let n = names(&out);
    assert!(n.contains(&"binaries/x86_64-windows/TrackedVehicle.dll".to_string()), "{n:?}");
    assert!(n.contains(&format!("{}/{}", references::FOLDER, references::MANIFEST)), "{n:?}");
    for m in references::MANOEUVRES {
        assert!(n.contains(&format!("{}/{}_out.csv", references::FOLDER, m.name)), "{n:?}");
    }
    assert!(read(&out, "documentation/index.html").contains("fmi-ls-ref.html"));
    // An FMI 2.0 platform name is refused for FMI 3.0, and vice versa.
    let o = Command::new(env!("CARGO_BIN_EXE_package-fmu"))
        .args(["--fmi-version", "3", "--no-build", "--binary"])
        .arg(format!("win64={}", dll.display()))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown platform \"win64\" for FMI 3.0"));
    let o = Command::new(env!("CARGO_BIN_EXE_package-fmu"))
        .args(["--no-build", "--binary"])
        .arg(format!("x86_64-windows={}", dll.display()))
        .output()
        .unwrap();
    assert!(!o.status.success());
    // The Feedthrough has no FMI 3.0 binary and no reference runs.
    let o = Command::new(env!("CARGO_BIN_EXE_package-fmu")).args(["--model", "Feedthrough", "--references", "--no-build"]).output().unwrap();
    assert!(!o.status.success());
}
