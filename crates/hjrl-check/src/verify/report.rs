//! What the checker says: the checks, the verdict, the table, the problem print-back, and
//! the one function that writes the verdict line ([`print_verdict`]).
//!
//! Every number printed here was produced by `exact.rs` (outward decimal printing or exact
//! rationals); nothing here computes a bound.

use super::exact;
use super::interval_model::IntervalModel;
use crate::format::error::InputError;
use crate::format::problem_model::{HorizonModel, ProblemModel, SystemModel};
use crate::format::problem_v1::{CostKind, Mode};
use crate::format::report_v1::{self, CheckReport, Inputs, Status, Verdict, REPORT_SCHEMA};
use num_rational::BigRational;
use std::io::{self, Write};
use std::time::Duration;

/// The result of checking a certificate that could be read.
#[derive(Clone, Debug, PartialEq)]
pub struct Report {
    /// `sign`: the cell grid's shape and the top-level class of every cell (`--cells-out`).
    pub cells: Option<(Vec<usize>, Vec<i8>)>,
    /// The checks, in the order they are reported.
    pub checks: Vec<CheckReport>,
    /// The hashes of everything the verdict is about.
    pub inputs: Inputs,
    /// Wall-clock time of the whole run.
    pub elapsed: Duration,
    /// Wall-clock time of the operator sweeps only.
    pub sweep_time: Duration,
    /// Node-checks done by the sweeps (nodes x actions x sweeps).
    pub node_checks: u64,
    /// `hjb_residual` of a network: the starting cells' shape and their proved bounds
    /// (`--hjb-plot`).
    pub hjb_cells: Option<(Vec<usize>, Vec<f64>)>,
}

impl Report {
    /// `Verified` iff there is at least one check and every check passed.
    pub fn verdict(&self) -> Verdict {
        let all = !self.checks.is_empty() && self.checks.iter().all(|c| c.status == Status::Pass);
        if all {
            Verdict::Verified
        } else {
            Verdict::Refuted
        }
    }

    /// Names of the failing checks, in report order, without repetitions.
    pub fn failing(&self) -> Vec<&str> {
        let mut out: Vec<&str> = Vec::new();
        for c in self.checks.iter().filter(|c| c.status == Status::Fail) {
            if !out.contains(&c.name.as_str()) {
                out.push(&c.name);
            }
        }
        out
    }

    /// The `hjrl/report/v1` document.
    pub fn to_wire(&self) -> report_v1::Report {
        report_v1::Report {
            schema: REPORT_SCHEMA.to_string(),
            verdict: self.verdict(),
            checks: self.checks.clone(),
            inputs: self.inputs.clone(),
            elapsed_s: self.elapsed.as_secs_f64(),
            error: None,
        }
    }
}

/// Appended to the grid rows that measure a distance to hjrl's operator (`bellman_residual`,
/// `finite_horizon`): what that distance means for a value hjrl did not compute.
pub const SCHEME_GAP: &str = "; the distance to hjrl's own semi-Lagrangian scheme on this grid: for a value computed by another scheme, the gap between the two schemes, not an error (proofs-notes/foreign_values.md)";

/// The `hjrl/report/v1` document of a run that could not check its input.
pub fn error_wire(inputs: Inputs, err: &InputError, elapsed: Duration) -> report_v1::Report {
    report_v1::Report {
        schema: REPORT_SCHEMA.to_string(),
        verdict: Verdict::Error,
        checks: Vec::new(),
        inputs,
        elapsed_s: elapsed.as_secs_f64(),
        error: Some(err.to_string()),
    }
}

/// A check row.
pub fn check(
    name: &str,
    pass: bool,
    claimed: Option<String>,
    proved: Option<String>,
    detail: impl Into<String>,
) -> CheckReport {
    CheckReport {
        name: name.to_string(),
        status: if pass { Status::Pass } else { Status::Fail },
        claimed,
        proved,
        detail: detail.into(),
        cells: None,
        area_fraction: None,
        mismatches: None,
        attained_at: None,
        histogram: None,
    }
}

/// What a run ended in.
#[derive(Clone, Copy, Debug)]
pub enum Outcome<'a> {
    Checked(&'a Report),
    Error(&'a InputError),
}

/// 0 verified, 1 refuted (a check failed or a claim is unchecked), 2 input not checkable.
pub fn exit_code(o: Outcome<'_>) -> u8 {
    match o {
        Outcome::Checked(r) => match r.verdict() {
            Verdict::Verified => 0,
            Verdict::Refuted => 1,
            Verdict::Error => 2,
        },
        Outcome::Error(_) => 2,
    }
}

/// Writes the verdict line. The only place in the program that writes `verdict: `; it says
/// `verified` exactly when [`exit_code`] is 0.
pub fn print_verdict(out: &mut dyn Write, o: Outcome<'_>) -> io::Result<()> {
    let line = match o {
        Outcome::Checked(r) => match r.verdict() {
            Verdict::Verified => "verified".to_string(),
            _ => format!("refuted ({})", r.failing().join(", ")),
        },
        Outcome::Error(e) => format!("error: {e}"),
    };
    writeln!(out, "verdict: {line}")
}

fn cell(s: &Option<String>) -> &str {
    s.as_deref().unwrap_or("-")
}

/// `12.345 ms` from a duration, in integers.
fn millis(d: Duration) -> String {
    let us = d.as_micros();
    format!("{}.{:03} ms", us / 1000, us % 1000)
}

/// Writes the table of checks (check, status, claimed, proved, then the detail indented).
pub fn print_table(out: &mut dyn Write, r: &Report) -> io::Result<()> {
    writeln!(
        out,
        "{:<22} {:<6} {:<24} proved",
        "check", "status", "claimed"
    )?;
    for c in &r.checks {
        let status = match c.status {
            Status::Pass => "pass",
            Status::Fail => "FAIL",
        };
        writeln!(
            out,
            "{:<22} {:<6} {:<24} {}",
            c.name,
            status,
            cell(&c.claimed),
            cell(&c.proved)
        )?;
        if !c.detail.is_empty() {
            writeln!(out, "    {}", c.detail)?;
        }
    }
    if r.node_checks == 0 {
        return writeln!(out, "total {}", millis(r.elapsed));
    }
    let per = r.sweep_time.as_nanos() / u128::from(r.node_checks);
    writeln!(
        out,
        "{} node-checks in {} ({per} ns per node-check); total {}",
        r.node_checks,
        millis(r.sweep_time),
        millis(r.elapsed)
    )
}

fn q(x: &BigRational) -> String {
    exact::fmt_rational(x)
}

fn qvec(v: &[BigRational]) -> String {
    let parts: Vec<String> = v.iter().map(q).collect();
    format!("[{}]", parts.join(", "))
}

/// The problem as the checker understood it: the validated model's exact values.
/// Every field that changes the mathematics is printed, and the canonical JSON of the
/// embedded problem (`canonical_json`) ends the text, so nothing is left out.
pub fn render_problem(p: &ProblemModel, m: &IntervalModel, canonical_json: &str) -> String {
    let mut s = String::new();
    let mut line = |t: String| {
        s.push_str(&t);
        s.push('\n');
    };
    line("problem as validated by hjrl-verify (exact values)".into());
    line(format!(
        "  canonical problem sha256: {}",
        crate::format::sha256_hex(canonical_json.as_bytes())
    ));
    let kind = serde_json::to_string(&p.system.kind()).unwrap_or_default();
    let kind = kind.trim_matches('"');
    let (n, nu) = (p.dim, p.control_dim);
    match &p.system {
        SystemModel::Linear { a, b, .. } => {
            line(format!("  system: {kind}, x' = A x + B u, n = {n}, m = {nu}"));
            for (i, r) in a.iter().enumerate() {
                line(format!("    A[{i}] = {}", qvec(r)));
            }
            for (i, r) in b.iter().enumerate() {
                line(format!("    B[{i}] = {}", qvec(r)));
            }
        }
        SystemModel::Dubins3d { speed } => line(format!(
            "  system: {kind}, x' = v cos th, y' = v sin th, th' = u, v = {}",
            q(speed)
        )),
        SystemModel::Air3d {
            evader_speed,
            pursuer_speed,
        } => line(format!(
            "  system: {kind}, x' = -v_e + v_p cos psi + u y, y' = v_p sin psi - u x, psi' = d - u, v_e = {}, v_p = {}",
            q(evader_speed),
            q(pursuer_speed)
        )),
    }
    line(format!(
        "  controls: box lo = {}, hi = {}",
        qvec(&p.u_lo),
        qvec(&p.u_hi)
    ));
    for (k, u) in p.actions.iter().enumerate() {
        line(format!("    action {k}: {}", qvec(u)));
    }
    if p.is_game() {
        line(format!(
            "  disturbances: box lo = {}, hi = {}",
            qvec(&p.d_lo),
            qvec(&p.d_hi)
        ));
        for (k, d) in p.disturbances.iter().enumerate() {
            line(format!("    disturbance {k}: {}", qvec(d)));
        }
    }
    let coords: Vec<String> = p.cost.coords.iter().map(|c| c.to_string()).collect();
    match p.cost.kind {
        CostKind::Travel => line(format!(
            "  cost: travel h(x) = alpha min(0, ||x_D|| - r), alpha = {}, r = {}, D = [{}]",
            q(&p.cost.alpha),
            q(&p.cost.radius),
            coords.join(", ")
        )),
        CostKind::Reach => line(format!(
            "  cost: reach l(x) = ||x_D|| - r, r = {}, D = [{}]",
            q(&p.cost.radius),
            coords.join(", ")
        )),
    }
    line(format!(
        "  mode: {}",
        match p.mode {
            Mode::Reach => "reach (min over actions)",
            Mode::Avoid => "avoid (max over actions)",
        }
    ));
    line(format!("  lambda = {}, dt = {}", q(&p.lambda), q(&p.dt)));
    line(format!(
        "  gamma = e^(-lambda dt) in [{}, {}], w in [{}, {}]",
        exact::print_lower(m.gamma.inf()),
        exact::print_upper(m.gamma.sup()),
        exact::print_lower(m.w.inf()),
        exact::print_upper(m.w.sup())
    ));
    match &p.horizon {
        HorizonModel::Infinite => line("  horizon: infinite (discounted fixed point)".into()),
        HorizonModel::Finite { t, steps } => line(format!(
            "  horizon: finite, T = {}, K = T/dt = {steps} steps",
            q(t)
        )),
    }
    let word = |v: serde_json::Result<String>| v.unwrap_or_default().trim_matches('"').to_string();
    for (k, ax) in p.axes.iter().enumerate() {
        line(format!(
            "  grid axis {k}: lo = {}, hi = {}, nodes = {}, spacing = {}, boundary = {}",
            q(&ax.lo),
            q(&ax.hi),
            ax.nodes,
            q(&ax.spacing()),
            word(serde_json::to_string(&ax.boundary))
        ));
    }
    line(format!("  nodes: {}", p.node_count));
    line(format!(
        "  discretization: step = {} ({}), sign gate = {} ({})",
        word(serde_json::to_string(&p.step)),
        match p.step {
            crate::format::problem_v1::Step::Euler => "foot x + dt f(x, u)",
            crate::format::problem_v1::Step::Exact => "foot by the exact flow over dt",
        },
        word(serde_json::to_string(&p.sign_gate)),
        match p.sign_gate {
            crate::format::problem_v1::SignGate::None => "no gate",
            crate::format::problem_v1::SignGate::Reach => {
                "travel continuation kept only where the reach recursion is negative at the foot"
            }
        }
    ));
    line(format!("  canonical problem JSON: {canonical_json}"));
    s
}

/// A progress bar on stderr; drawn only when asked for and stderr is a terminal. It only
/// receives counts: nothing it does reaches a check.
pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
}

impl Progress {
    /// No bar.
    pub fn hidden() -> Progress {
        Progress { bar: None }
    }

    /// A bar over `total` node evaluations when `enabled` and stderr is a terminal.
    pub fn new(enabled: bool, total: u64) -> Progress {
        use std::io::IsTerminal;
        if !enabled || !std::io::stderr().is_terminal() {
            return Progress::hidden();
        }
        let bar = indicatif::ProgressBar::new(total);
        if let Ok(style) =
            indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} nodes ({eta})")
        {
            bar.set_style(style);
        }
        bar.set_message("checking");
        Progress { bar: Some(bar) }
    }

    /// Counts `n` more node evaluations.
    pub fn inc(&self, n: usize) {
        if let Some(b) = &self.bar {
            b.inc(u64::try_from(n).unwrap_or(u64::MAX));
        }
    }

    /// Removes the bar.
    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
