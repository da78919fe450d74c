//! `documentation/index.html` of the FMU, generated from the variable table
//! (no hand-edited copy to drift out of date).

use fmi2_description::xml::{effective_initial, ModelDescription};
use fmi2_description::{Causality, Initial, Kind, ModelInfo, Variable};
use model_description::{by_name, MODEL_NAME, VARIABLES};
use std::fmt::Write;

fn guid() -> String {
    crate::guid()
}

/// Escapes text for HTML element content and attribute values.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// A number for people: `0.025`, `1e-6`, `1e7`.
pub fn fmt_num(x: f64) -> String {
    let a = x.abs();
    if x != 0.0 && !(1e-3..1e6).contains(&a) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

fn causality(c: Causality) -> &'static str {
    match c {
        Causality::Parameter => "parameter",
        Causality::CalculatedParameter => "calculated parameter",
        Causality::Input => "input",
        Causality::Output => "output",
        Causality::Local => "local",
    }
}

/// (type, unit, start, min, max) as display strings; "" for absent.
fn columns(v: &Variable) -> [String; 5] {
    let o = |x: Option<String>| x.unwrap_or_default();
    match v.kind {
        Kind::Real {
            start,
            min,
            max,
            unit,
        } => [
            "Real".into(),
            unit.unwrap_or("").into(),
            o(start.map(fmt_num)),
            o(min.map(fmt_num)),
            o(max.map(fmt_num)),
        ],
        Kind::Integer { start, min, max } => [
            "Integer".into(),
            String::new(),
            o(start.map(|x| x.to_string())),
            o(min.map(|x| x.to_string())),
            o(max.map(|x| x.to_string())),
        ],
        Kind::Boolean { start } => [
            "Boolean".into(),
            String::new(),
            o(start.map(|x| x.to_string())),
            String::new(),
            String::new(),
        ],
        Kind::String { start } => [
            "String".into(),
            String::new(),
            o(start.map(String::from)),
            String::new(),
            String::new(),
        ],
    }
}

/// Start value of a Real parameter, for the prose.
fn real_start(name: &str) -> String {
    match by_name(name).map(|v| v.kind) {
        Some(Kind::Real {
            start: Some(s),
            unit,
            ..
        }) => format!(
            "{} {}",
            fmt_num(s),
            unit.filter(|u| *u != "1").unwrap_or("")
        )
        .trim_end()
        .to_string(),
        _ => "?".into(),
    }
}

const STYLE: &str = "body{font-family:sans-serif;max-width:70em;margin:2em auto;padding:0 1em;line-height:1.4}\
table{border-collapse:collapse}th,td{border:1px solid #bbb;padding:.2em .5em;text-align:left;vertical-align:top}\
th{background:#eee}td.n{text-align:right;font-family:monospace}code{background:#f4f4f4}";

/// The table of every variable (name, causality, type, unit, start, min,
/// max, value reference, description).
fn variables_table(w: &mut String, variables: &[Variable]) {
    w.push_str(
        "<h2>Variables</h2>\n<table>\n<tr><th>name</th><th>causality</th><th>type</th><th>unit</th>\
         <th>start</th><th>min</th><th>max</th><th>value ref.</th><th>description</th></tr>\n",
    );
    for v in variables {
        let [ty, unit, start, min, max] = columns(v);
        let start = if effective_initial(v) == Some(Initial::Calculated) {
            "(calculated)".to_string()
        } else {
            start
        };
        let _ = writeln!(
            w,
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td class=\"n\">{}</td>\
             <td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td>{}</td></tr>",
            escape(v.name),
            causality(v.causality),
            ty,
            escape(&unit),
            escape(&start),
            escape(&min),
            escape(&max),
            v.value_reference,
            escape(v.description)
        );
    }
    w.push_str("</table>\n");
}

/// The page of a model without prose of its own: name, description, GUID,
/// default experiment, the variables.
pub fn generic_index_html(info: &ModelInfo) -> String {
    let mut h = String::new();
    let w = &mut h;
    let guid = ModelDescription::new(info).guid();
    let _ = write!(
        w,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{name} FMU</title>\n\
         <style>{STYLE}</style>\n</head>\n<body>\n<h1>{name} (FMI 2.0 Co-Simulation)</h1>\n<p>{desc}</p>\n\
         <p>GUID <code>{guid}</code>. Default experiment 0&ndash;{stop} s, communication step {step} s.</p>\n",
        name = escape(info.model_name),
        desc = escape(info.description),
        guid = escape(&guid),
        stop = fmt_num(info.default_experiment.stop_time),
        step = fmt_num(info.default_experiment.step_size),
    );
    variables_table(w, info.variables);
    w.push_str("</body>\n</html>\n");
    h
}

/// The TrackedVehicle's page.
pub fn index_html() -> String {
    let mut h = String::new();
    let w = &mut h;
    let _ = write!(
        w,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{name} FMU</title>\n\
         <style>{STYLE}</style>\n</head>\n<body>\n<h1>{name}: tracked-vehicle dynamic model (FMI 2.0 Co-Simulation)</h1>\n",
        name = escape(MODEL_NAME)
    );
    let _ = write!(
        w,
        "<p>A planar dynamic model of a small tracked vehicle driven by two sprockets: body-frame \
         longitudinal, lateral and yaw dynamics (eqs (1)&ndash;(3)), track slip (eq (6)), soil shear traction \
         after Janosi&ndash;Hanamoto (eqs (4)&ndash;(5)), rolling resistance (eq (9)), lateral soil resistance \
         with the shift <i>d<sub>s</sub></i> of the instantaneous centre of rotation (eqs (10)&ndash;(13)), \
         stiction (eq (16)) and the global kinematics (eqs (14)&ndash;(15)). Inputs are the two sprocket speeds; \
         outputs are the pose, body velocities and accelerations, slips, tractive forces and \
         <i>d<sub>s</sub></i>.</p>\n\
         <p><b>Reference.</b> Ruslan, Ani Sirafudin, Amer, Hudha et al., \
         &ldquo;Development and validation of tracked vehicle dynamic model for model-based path tracking \
         control&rdquo;: equations (1)&ndash;(16) and Table 1 (parameters of the miniature tracked vehicle \
         used in the paper). The paper's three validation manoeuvres are 10 s runs at \
         &omega;<sub>L</sub>/&omega;<sub>R</sub> = 4/4, 4/2 and 2/4 rad/s.</p>\n\
         <p>GUID <code>{guid}</code>. Default experiment 0&ndash;{stop} s, communication step {step} s.</p>\n",
        guid = escape(&guid()),
        stop = fmt_num(model_description::INFO.default_experiment.stop_time),
        step = fmt_num(model_description::INFO.default_experiment.step_size),
    );

    variables_table(w, VARIABLES);

    let _ = write!(
        w,
        "<h2>Model options</h2>\n<ul>\n\
         <li><code>traction_law</code>: 0 (default) the Janosi&ndash;Hanamoto shear factor with the \
         contact length <i>L</i> = 2<i>l</i>, \
         <i>s</i>(<i>i</i>) = 1 &minus; <i>K</i>/(<i>i L</i>)&middot;(1 &minus; e<sup>&minus;<i>i L</i>/<i>K</i></sup>); \
         1 eq (4) as printed, <i>s</i>(<i>i</i>) = 1 &minus; (<i>K</i>/<i>l</i>)/<i>i</i>&middot;(1 &minus; e<sup>&minus;<i>i</i></sup>). \
         Both give <i>s</i>(0) = 0; the tractive force is <i>F</i><sub>max</sub>&middot;<i>s</i>(|<i>i</i>|)&middot;sign(<i>i</i>).</li>\n\
         <li><code>coupling</code>: true (default) reads eqs (1)&ndash;(2) as body-frame accelerations, \
         u&#775; = a<sub>x</sub> + v r, v&#775; = a<sub>y</sub> &minus; u r; false drops the coupling terms.</li>\n\
         <li><code>v_eps</code> = {v_eps}, <code>r_eps</code> = {r_eps}: the bands that stand for zero speed \
         in the slip denominator and the stiction rule.</li>\n</ul>\n\
         <h2>Solvers</h2>\n<ul>\n\
         <li><code>solver</code> = 0: the paper's set-up, fixed-step Bogacki&ndash;Shampine (ode3) with \
         step <code>h</code> = {h}, inputs held over each step. With these parameters the traction is \
         stiff at low slip velocities, and this set-up chatters and is inaccurate at low speed: it is there \
         to reproduce the paper.</li>\n\
         <li><code>solver</code> = 1 (default): the adaptive solver that gives the converged solution of \
         the ODE, with tolerances <code>rtol</code> = {rtol} (overridden by the tolerance of \
         fmi2SetupExperiment) and <code>atol</code> = {atol}, largest step <code>h</code>.</li>\n\
         <li>Internal steps never cross a communication point.</li>\n</ul>\n",
        v_eps = escape(&real_start("v_eps")),
        r_eps = escape(&real_start("r_eps")),
        h = escape(&real_start("h")),
        rtol = escape(&real_start("rtol")),
        atol = escape(&real_start("atol")),
    );

    let _ = write!(
        w,
        "<h2>How the printed equations are read</h2>\n\
         <p>Several equations cannot be implemented exactly as printed. The FMU follows one reading of each:</p>\n<ul>\n\
         <li><b>Slip (eq (6))</b>: sign fixed so that driving is positive, and the denominator made safe for \
         a stopped track: <i>i</i> = (<i>r</i>&omega; &minus; <i>v</i>) / max(|<i>r</i>&omega;|, |<i>v</i>|, \
         <code>v_eps</code>), with track speeds <i>v</i><sub>L,R</sub> = <i>u</i> &#8723; <i>b r</i> (eqs (7)&ndash;(8)). \
         As printed, the sign makes the vehicle run away and a stopped track divides by zero.</li>\n\
         <li><b>Maximum traction (eq (5))</b>: <i>F</i><sub>max</sub> = <i>A</i>(<i>c</i> + <i>p</i> tan &phi;), \
         <i>p</i> = <i>m g</i>/<i>A</i>, per track: tan &phi; of the soil friction angle, where the paper \
         prints tan &psi;.</li>\n\
         <li><b>Traction law (eq (4))</b>: Janosi&ndash;Hanamoto with contact length <i>L</i> = 2<i>l</i> by \
         default; the printed form is available as <code>traction_law</code> = 1.</li>\n\
         <li><b>Stiction (eq (16))</b>: for each of <i>u</i>, <i>v</i>, <i>r</i> a band |<i>w</i>| &lt; \
         &epsilon; stands for <i>w</i> = 0. Inside it, if the applied force cannot overcome the friction \
         capacity, the friction is &minus;<i>f w</i>/&epsilon;: a stopped vehicle comes exactly to rest \
         instead of creeping; otherwise the vehicle breaks away.</li>\n\
         <li><b>Yaw moment (eq (3))</b>: the resisting moment <i>M</i><sub>r</sub> = 2 <i>f</i><sub>y</sub>\
         (<i>l</i>&sup2; &minus; <i>d</i><sub>s</sub>&sup2;) always opposes the rotation (the paper gives \
         it no sign); rolling resistance cancels in yaw.</li>\n\
         <li><b>Lateral force (eqs (10)&ndash;(13))</b>: <i>f</i><sub>y</sub> = &mu;<sub>y</sub> <i>m g</i>/(2<i>l</i>); \
         the soil resists the body-frame lateral force &minus;<i>m u r</i>, and <i>d</i><sub>s</sub> = \
         <i>F</i><sub>y</sub>/(4 <i>f</i><sub>y</sub>) reaches &plusmn;<i>l</i> when the vehicle skids.</li>\n</ul>\n\
         <h2>Table 1 quirks, kept as printed</h2>\n<ul>\n\
         <li><code>c</code> = {c}: the printed cohesion (Wong's heavy-clay row has 68.95 kPa); with the \
         printed value cohesion is negligible and the traction is almost purely frictional.</li>\n\
         <li><code>V0</code> = {v0}: the initial speed is faster than <i>r</i>&omega; = 0.1 m/s at 4 rad/s, \
         so every paper manoeuvre starts by braking.</li>\n</ul>\n\
         </body>\n</html>\n",
        c = escape(&real_start("c")),
        v0 = escape(&real_start("V0")),
    );
    h
}

/// The TrackedVehicle's page in the FMI 3.0 FMU: the same page, with the
/// FMI 3.0 interfaces, identity and function names, and what the FMI 3.0
/// layer adds to the variable table.
pub fn index_html_fmi3() -> String {
    let token = fmi3::xml::ModelDescription::new(&model_description::tracked_vehicle::INFO).instantiation_token();
    let mut h = index_html()
        .replace("(FMI 2.0 Co-Simulation)", "(FMI 3.0 Co-Simulation and Model Exchange)")
        .replace(&format!("GUID <code>{}</code>", escape(&guid())), &format!("Instantiation token <code>{}</code>", escape(&token)));
    for (a, b) in fmi3::xml::FMI3_WORDING {
        h = h.replace(a, b);
    }
    let para = format!(
        "<h2>FMI 3.0</h2>\n<p>The same model code as the FMI 2.0 FMU, exported by the generic FMI 3.0 layer. \
         Enumerations (<code>traction_law</code>, <code>solver</code>, <code>lateral_law</code>, \
         <code>mode_selection</code>) are FMI 3.0 Enumerations, read and written with fmi3GetInt64/fmi3SetInt64. \
         The layer adds <code>time</code> (the independent variable, value reference {time}) and the event \
         indicators <code>eventIndicator[1]</code>&hellip; (value references from {ei}, read-only). Partial \
         derivatives are exact, directional and adjoint.</p>\n",
        time = fmi3::vr::TIME,
        ei = fmi3::vr::FIRST_EVENT_INDICATOR
    );
    match h.find("<h2>") {
        Some(i) => h.insert_str(i, &para),
        None => h.push_str(&para),
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escape_handles_markup() {
        assert_eq!(
            escape("a<b & \"c\" > 'd'"),
            "a&lt;b &amp; &quot;c&quot; &gt; &#39;d&#39;"
        );
    }

    #[test]
    fn every_variable_has_a_row_with_its_values() {
        let html = index_html();
        assert_eq!(html.matches("<tr><td><code>").count(), VARIABLES.len());
        for v in VARIABLES {
            let row_start = html
                .find(&format!("<tr><td><code>{}</code></td>", escape(v.name)))
                .unwrap();
            let row = &html[row_start..row_start + html[row_start..].find("</tr>").unwrap()];
            assert!(row.contains(&escape(v.description)), "{}", v.name);
            assert!(row.contains(causality(v.causality)), "{}", v.name);
            if let Kind::Real {
                start: Some(s),
                unit: Some(u),
                ..
            } = v.kind
            {
                assert!(
                    row.contains(&format!("<td class=\"n\">{}</td>", fmt_num(s))),
                    "{}: {row}",
                    v.name
                );
                assert!(
                    row.contains(&format!("<td>{}</td>", escape(u))),
                    "{}",
                    v.name
                );
            }
        }
    }

    #[test]
    fn states_the_table1_values_from_the_table() {
        let html = index_html();
        assert!(html.contains("<code>c</code> = 0.6895 Pa"));
        assert!(html.contains("<code>V0</code> = 0.228 m/s"));
        assert!(html.contains(&guid()));
    }

    #[test]
    fn numbers_read_back() {
        for x in [0.025, 1e-6, 1e-12, 1e7, 0.0, -1e9, 9.81, 0.6895] {
            assert_eq!(fmt_num(x).parse::<f64>().unwrap(), x);
        }
    }
}
