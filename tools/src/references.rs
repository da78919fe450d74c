//! Reference results that travel with the FMU, as the modelica
//! Reference-FMUs ship them: the layered standard FMI-LS-REF
//! (`org.fmi-standard.fmi-ls-ref`, version 1.0.0-alpha.1), in both the FMI
//! 2.0 and the FMI 3.0 FMU:
//!
//! ```text
//! extra/org.fmi-standard.fmi-ls-ref/fmi-ls-manifest.xml   the manifest (<fmiReferences>, one <Related> per file)
//! extra/org.fmi-standard.fmi-ls-ref/<run>_in.csv          the run's inputs (role testcase)
//! extra/org.fmi-standard.fmi-ls-ref/<run>_out.csv         every output on the run's grid (role result)
//! documentation/fmi-ls-ref.html                           how they were made and how to compare (role document)
//! ```
//!
//! The runs are the paper's three manoeuvres (ω_L/ω_R = 4/4, 4/2, 2/4
//! rad/s from t = 0, 10 s, every parameter at its start value), computed
//! here, at package time, by the model itself (crate `tracked_vehicle`
//! through its Co-Simulation trait, no FFI) on the grid an importer uses
//! with the default experiment: communication points t_k = k·0.01 s, each
//! step t_{k+1} − t_k (as fmpy computes them), no tolerance given, stop time
//! set. An importer that runs the FMU that way (fmpy's `simulate_fmu` with
//! `output_interval = 0.01`, FMI 2.0 or 3.0) gets these numbers exactly.
//! Values are written in Rust's shortest round-trip form (every f64 reads
//! back bitwise).

use fmi2::{CoSimulation, Model};
use fmi2_description::{Causality, Kind};
use model_description::tracked_vehicle::{vr, INFO};
use serde::Serialize;
use std::fmt::Write as _;
use tracked_vehicle::model::TrackedVehicle;

use crate::Entry;

/// The folder of the layered standard inside the FMU.
pub const FOLDER: &str = "extra/org.fmi-standard.fmi-ls-ref";
/// The manifest's name (FMI-LS-REF, "Structure of the FMU Archive").
pub const MANIFEST: &str = "fmi-ls-manifest.xml";
/// The documentation page the standard recommends.
pub const DOCUMENTATION: &str = "documentation/fmi-ls-ref.html";
pub const LS_NAME: &str = "org.fmi-standard.fmi-ls-ref";
pub const LS_VERSION: &str = "1.0.0-alpha.1";
/// Fixed by the layered standard's schema.
pub const LS_DESCRIPTION: &str = "Layered Standard providing information on related files included in an FMU.";

/// One reference run: constant sprocket speeds from t = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Manoeuvre {
    /// File stem (`<name>_in.csv`, `<name>_out.csv`).
    pub name: &'static str,
    pub title: &'static str,
    pub omega_l: f64,
    pub omega_r: f64,
}

/// The paper's three manoeuvres (10 s; V0 = 0.228 m/s and the rest of
/// Table 1 as start values).
pub const MANOEUVRES: [Manoeuvre; 3] = [
    Manoeuvre { name: "forward", title: "forward, 4/4 rad/s", omega_l: 4.0, omega_r: 4.0 },
    Manoeuvre { name: "right", title: "right turn, 4/2 rad/s", omega_l: 4.0, omega_r: 2.0 },
    Manoeuvre { name: "left", title: "left turn, 2/4 rad/s", omega_l: 2.0, omega_r: 4.0 },
];

/// The grid of the default experiment.
pub fn grid() -> (f64, f64, f64) {
    let de = INFO.default_experiment;
    (de.start_time, de.stop_time, de.step_size)
}

/// Names and value references of the outputs, in table order.
pub fn outputs() -> Vec<(&'static str, u32)> {
    INFO.variables
        .iter()
        .filter(|v| v.causality == Causality::Output && matches!(v.kind, Kind::Real { .. }))
        .map(|v| (v.name, v.value_reference))
        .collect()
}

/// The run: rows of `[t, outputs...]` at every communication point.
pub fn simulate(m: &Manoeuvre) -> Result<Vec<Vec<f64>>, String> {
    let (start, stop, h) = grid();
    let outs = outputs();
    let vrs: Vec<u32> = outs.iter().map(|o| o.1).collect();
    let mut model = TrackedVehicle::new();
    let e = |what: &str, err: fmi2::ModelError| format!("reference run {}: {what}: {}", m.name, err.message());
    model.setup_experiment(start, Some(stop), None);
    model.set_real(vr::OMEGA_L, m.omega_l).map_err(|x| e("omega_L", x))?;
    model.set_real(vr::OMEGA_R, m.omega_r).map_err(|x| e("omega_R", x))?;
    model.exit_initialization().map_err(|x| e("initialization", x))?;
    let mut rows = Vec::new();
    let mut sample = |model: &mut TrackedVehicle, t: f64| -> Result<(), String> {
        let mut y = vec![0.0; vrs.len()];
        model.get_real(&vrs, &mut y).map_err(|x| e("outputs", x))?;
        let mut row = vec![t];
        row.extend(y);
        rows.push(row);
        Ok(())
    };
    sample(&mut model, start)?;
    let mut t = start;
    let mut k = 0u32;
    // fmpy's loop: the next point is start + (k+1)·h, the step the difference.
    while !(t > stop || is_close(t, stop)) {
        let mut next = start + f64::from(k + 1) * h;
        if next > stop && !is_close(next, stop) {
            next = stop;
        }
        model.do_step(next - t).map_err(|x| e(&format!("step at t = {t}"), x))?;
        t = next;
        k += 1;
        sample(&mut model, t)?;
    }
    Ok(rows)
}

/// Python's `math.isclose` with fmpy's tolerances (rel 1e-9, abs 0).
fn is_close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

/// A CSV of a header and rows, values in shortest round-trip form.
pub fn csv(header: &[&str], rows: &[Vec<f64>]) -> String {
    let mut s = header.join(",");
    s.push('\n');
    for r in rows {
        let cells: Vec<String> = r.iter().map(|x| format!("{x:?}")).collect();
        s.push_str(&cells.join(","));
        s.push('\n');
    }
    s
}

#[derive(Serialize)]
#[serde(rename = "fmiReferences")]
struct FmiReferences<'a> {
    #[serde(rename = "@xmlns:fmi-ls")]
    xmlns: &'a str,
    #[serde(rename = "@fmi-ls:fmi-ls-name")]
    name: &'a str,
    #[serde(rename = "@fmi-ls:fmi-ls-version")]
    version: &'a str,
    #[serde(rename = "@fmi-ls:fmi-ls-description")]
    description: &'a str,
    #[serde(rename = "Related")]
    related: Vec<Related>,
}

#[derive(Serialize)]
struct Related {
    #[serde(rename = "@type")]
    mime: &'static str,
    #[serde(rename = "@source")]
    source: String,
    #[serde(rename = "@role")]
    role: &'static str,
    #[serde(rename = "@description")]
    description: String,
    #[serde(rename = "Label", skip_serializing_if = "Vec::is_empty")]
    labels: Vec<Label>,
}

#[derive(Serialize)]
struct Label {
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "@description")]
    description: String,
}

/// The manifest: one `<Related>` per file (inputs, results, the page).
pub fn manifest() -> String {
    let (start, stop, h) = grid();
    let mut related = Vec::new();
    for m in &MANOEUVRES {
        let label = || Label {
            name: format!("manoeuvre:{}", m.name),
            description: format!("The paper's {} manoeuvre", m.title),
        };
        related.push(Related {
            mime: "text/csv",
            source: format!("{}_in.csv", m.name),
            role: "testcase",
            description: format!(
                "Inputs of the {}: omega_L = {:?}, omega_R = {:?} rad/s held from t = {start:?} to {stop:?} s; \
                 every parameter at its start value",
                m.title, m.omega_l, m.omega_r
            ),
            labels: vec![label()],
        });
        related.push(Related {
            mime: "text/csv",
            source: format!("{}_out.csv", m.name),
            role: "result",
            description: format!(
                "Every output of the {} on the communication grid of {h:?} s (Co-Simulation, the FMU's \
                 default solver, no tolerance set): computed by the model when the FMU was packaged",
                m.title
            ),
            labels: vec![label()],
        });
    }
    related.push(Related {
        mime: "text/html",
        source: "../../documentation/fmi-ls-ref.html".into(),
        role: "document",
        description: "How these reference results were computed, and how to compare a run with them".into(),
        labels: vec![],
    });
    let r = FmiReferences {
        xmlns: "http://fmi-standard.org/fmi-ls-manifest",
        name: LS_NAME,
        version: LS_VERSION,
        description: LS_DESCRIPTION,
        related,
    };
    let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let mut ser = quick_xml::se::Serializer::new(&mut s);
    ser.indent(' ', 2);
    r.serialize(ser).expect("the manifest structs serialize to XML");
    s.push('\n');
    s
}

/// `documentation/fmi-ls-ref.html`.
pub fn documentation(finals: &[(Manoeuvre, Vec<f64>)]) -> String {
    let (start, stop, h) = grid();
    let mut w = String::new();
    let _ = write!(
        w,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>TrackedVehicle: reference results</title>\n\
         </head>\n<body>\n<h1>Reference results (FMI-LS-REF)</h1>\n\
         <p>This FMU carries the results of the paper's three manoeuvres in <code>{FOLDER}/</code>, described by \
         <code>{MANIFEST}</code> (layered standard <code>{LS_NAME}</code> {LS_VERSION}). For each run: \
         <code>&lt;run&gt;_in.csv</code>, the two sprocket speeds (constant, from t = {start:?} s), and \
         <code>&lt;run&gt;_out.csv</code>, every output at every communication point.</p>\n\
         <p>How they were made: by the model itself when the FMU was packaged (its Co-Simulation interface, \
         the default solver), every parameter at its start value, start time {start:?} s, stop time {stop:?} s \
         (set), no tolerance given, communication points t<sub>k</sub> = {start:?} + k&middot;{h:?} s, each \
         step t<sub>k+1</sub> &minus; t<sub>k</sub>, inputs set before initialization and held.</p>\n\
         <p>How to compare: run the FMU as Co-Simulation with the same inputs, start and stop time and output \
         interval {h:?} s (fmpy: <code>simulate_fmu(fmu, stop_time={stop:?}, output_interval={h:?}, input=...)</code>) \
         and the outputs equal the CSV bitwise (FMI 2.0 and FMI 3.0 alike, the same model code); with other \
         communication steps the default solver's error control keeps them within about 1e-6 m. As Model \
         Exchange with a converged integrator (CVode, relative tolerance 1e-10) they agree within a few 1e-9 m.</p>\n\
         <table border=\"1\">\n<tr><th>run</th><th>&omega;<sub>L</sub>, &omega;<sub>R</sub> [rad/s]</th>\
         <th>X(10 s) [m]</th><th>Y(10 s) [m]</th><th>&psi;(10 s) [rad]</th></tr>\n"
    );
    for (m, last) in finals {
        let _ = writeln!(
            w,
            "<tr><td>{}</td><td>{:?}, {:?}</td><td>{:.5}</td><td>{:.5}</td><td>{:.5}</td></tr>",
            m.name, m.omega_l, m.omega_r, last[1], last[2], last[3]
        );
    }
    w.push_str("</table>\n</body>\n</html>\n");
    w
}

/// Every entry of the reference results: the page, the manifest, the CSVs.
pub fn entries() -> Result<Vec<Entry>, String> {
    let outs = outputs();
    let mut header = vec!["time"];
    header.extend(outs.iter().map(|o| o.0));
    let mut files = Vec::new();
    let mut finals = Vec::new();
    for m in &MANOEUVRES {
        let rows = simulate(m)?;
        let (start, stop, _) = grid();
        let inputs = csv(&["time", "omega_L", "omega_R"], &[vec![start, m.omega_l, m.omega_r], vec![stop, m.omega_l, m.omega_r]]);
        files.push(Entry { name: format!("{FOLDER}/{}_in.csv", m.name), bytes: inputs.into_bytes() });
        files.push(Entry { name: format!("{FOLDER}/{}_out.csv", m.name), bytes: csv(&header, &rows).into_bytes() });
        finals.push((*m, rows.last().cloned().unwrap_or_default()));
    }
    let mut out = vec![
        Entry { name: DOCUMENTATION.into(), bytes: documentation(&finals).into_bytes() },
        Entry { name: format!("{FOLDER}/{MANIFEST}"), bytes: manifest().into_bytes() },
    ];
    out.extend(files);
    Ok(out)
}

/// `documentation/index.html` with a link to the reference results (as
/// FMI-LS-REF recommends).
pub fn link_from_index(index: &str) -> String {
    let para = "<p><b>Reference results</b> of the paper's three manoeuvres travel with this FMU \
                (FMI-LS-REF): see <a href=\"fmi-ls-ref.html\">fmi-ls-ref.html</a>.</p>\n";
    match index.rfind("</body>") {
        Some(i) => format!("{}{para}{}", &index[..i], &index[i..]),
        None => format!("{index}{para}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_runs_are_the_papers_and_reach_its_figures() {
        let rows = simulate(&MANOEUVRES[1]).unwrap();
        assert_eq!(rows.len(), 1001);
        assert_eq!(rows[0][0], 0.0);
        assert_eq!(rows[1000][0], 10.0);
        // The README's table: right turn, FMU defaults (law 1): 0.24918, -0.52090, -2.26544.
        let last = &rows[1000];
        assert!((last[1] - 0.24918).abs() < 1e-5 && (last[2] + 0.52090).abs() < 1e-5 && (last[3] + 2.26544).abs() < 1e-5, "{last:?}");
        // The grid is fmpy's: t_k = k * 0.01.
        assert_eq!(rows[7][0], 7.0 * 0.01);
        // Mirror symmetry of the left and right turns.
        let left = simulate(&MANOEUVRES[2]).unwrap();
        assert!((left[1000][2] + last[2]).abs() < 1e-12);
    }

    #[test]
    fn csv_values_read_back_bitwise() {
        let x = [0.1 + 0.2, 1e-300, -2.265440715475931, 10.0];
        let text = csv(&["a", "b", "c", "d"], &[x.to_vec()]);
        let back: Vec<f64> = text.lines().nth(1).unwrap().split(',').map(|s| s.parse().unwrap()).collect();
        assert_eq!(back.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), x.iter().map(|v| v.to_bits()).collect::<Vec<_>>());
    }

    #[test]
    fn the_manifest_follows_the_layered_standard() {
        let m = manifest();
        for s in [
            "<fmiReferences",
            "xmlns:fmi-ls=\"http://fmi-standard.org/fmi-ls-manifest\"",
            "fmi-ls:fmi-ls-name=\"org.fmi-standard.fmi-ls-ref\"",
            "fmi-ls:fmi-ls-version=\"1.0.0-alpha.1\"",
            "fmi-ls:fmi-ls-description=\"Layered Standard providing information on related files included in an FMU.\"",
            "source=\"forward_out.csv\" role=\"result\"",
            "source=\"left_in.csv\" role=\"testcase\"",
            "source=\"../../documentation/fmi-ls-ref.html\" role=\"document\"",
        ] {
            assert!(m.contains(s), "{s} not in\n{m}");
        }
        // Every role is one the schema's pattern allows.
        for role in m.split("role=\"").skip(1).map(|r| r.split('"').next().unwrap()) {
            assert!(["testcase", "result", "document"].contains(&role), "{role}");
        }
        let e = entries().unwrap();
        let names: Vec<&str> = e.iter().map(|x| x.name.as_str()).collect();
        assert_eq!(names[..2], [DOCUMENTATION, "extra/org.fmi-standard.fmi-ls-ref/fmi-ls-manifest.xml"]);
        assert_eq!(names.len(), 2 + 2 * MANOEUVRES.len());
        let html = link_from_index("<html><body><p>x</p></body></html>");
        assert!(html.contains("fmi-ls-ref.html\">") && html.ends_with("</body></html>"));
    }
}
