//! Fixed-point and finite-horizon iterations over an [`Operator`] (untrusted, f64).

use super::operator::Operator;

/// Outcome of an iteration.
#[derive(Clone, Debug)]
pub struct Iterated {
    pub values: Vec<f64>,
    /// The greedy policy of the last backup (first optimal action index per node).
    pub policy: Vec<u16>,
    /// Outer iterations (synchronous sweeps, Gauss-Seidel sweeps or policy improvements).
    pub iterations: u64,
    /// Sweeps of the full operator plus policy-evaluation sweeps (one action per node).
    pub sweeps: u64,
    /// Sup-norm change of the last sweep.
    pub final_change: f64,
    /// True when the stopping rule was met before the iteration cap.
    pub converged: bool,
}

/// Called after each iteration with (iteration, change).
pub type Progress<'a> = &'a (dyn Fn(u64, f64) + Sync);

/// Synchronous value iteration V <- T V from V = 0 until the sup-norm change is below
/// `tol` or `max_iter` sweeps (the paper's method and stopping rule).
pub fn value_iteration<const D: usize>(
    op: &Operator<D>,
    tol: f64,
    max_iter: u64,
    progress: Progress<'_>,
) -> Iterated {
    let n = op.grid.len;
    let (mut v, mut next, mut policy) = (vec![0.0; n], vec![0.0; n], vec![0u16; n]);
    let mut change = f64::INFINITY;
    let mut k = 0;
    while k < max_iter {
        change = op.apply(&v, &mut next, &mut policy);
        std::mem::swap(&mut v, &mut next);
        k += 1;
        progress(k, change);
        if change < tol {
            break;
        }
    }
    Iterated {
        values: v,
        policy,
        iterations: k,
        sweeps: k,
        final_change: change,
        converged: change < tol,
    }
}

/// In-place Gauss-Seidel sweeps, alternating forward and backward node order, from V = 0,
/// until the Bellman residual max |T V - V| is below `tol` (checked whenever a sweep
/// changes less than `tol`). Same fixed point as value iteration.
pub fn gauss_seidel<const D: usize>(
    op: &Operator<D>,
    tol: f64,
    max_iter: u64,
    progress: Progress<'_>,
) -> Iterated {
    let n = op.grid.len;
    let mut v = vec![0.0; n];
    let mut change = f64::INFINITY;
    let mut k = 0;
    let mut sweeps = 0;
    let mut converged = false;
    while k < max_iter {
        change = 0.0;
        let mut update = |i: usize, v: &mut Vec<f64>| {
            let val = op.backup(v, i).0;
            change = f64::max(change, (val - v[i]).abs());
            v[i] = val;
        };
        if k % 2 == 0 {
            (0..n).for_each(|i| update(i, &mut v));
        } else {
            (0..n).rev().for_each(|i| update(i, &mut v));
        }
        k += 1;
        sweeps += 1;
        progress(k, change);
        if change < tol {
            sweeps += 1;
            if op.residual(&v).0 < tol {
                converged = true;
                break;
            }
        }
    }
    let mut policy = vec![0u16; n];
    let mut next = vec![0.0; n];
    op.apply(&v, &mut next, &mut policy);
    Iterated {
        values: v,
        policy,
        iterations: k,
        sweeps,
        final_change: change,
        converged,
    }
}

/// Howard's policy iteration, started by value iteration: synchronous sweeps run until the
/// greedy policy has not changed for [`STABLE_SWEEPS`] sweeps; then that policy is evaluated
/// exactly by [`evaluate_policy`] (a Howard step). If the residual max |T V - V| is then
/// still above `tol`, sweeping resumes. Stops when the residual is below `tol`. The fixed
/// point is that of value iteration; only the measured residual is claimed.
pub fn policy_iteration<const D: usize>(
    op: &Operator<D>,
    tol: f64,
    max_iter: u64,
    progress: Progress<'_>,
) -> Iterated {
    let n = op.grid.len;
    let (mut v, mut next) = (vec![0.0; n], vec![0.0; n]);
    let (mut policy, mut previous) = (vec![0u16; n], vec![u16::MAX; n]);
    let (mut k, mut sweeps, mut stable) = (0, 0, 0);
    let mut residual = f64::INFINITY;
    let mut converged = false;
    while k < max_iter {
        residual = op.apply(&v, &mut next, &mut policy);
        sweeps += 1;
        k += 1;
        progress(k, residual);
        if residual < tol {
            converged = true;
            break;
        }
        std::mem::swap(&mut v, &mut next);
        stable = if policy == previous { stable + 1 } else { 0 };
        std::mem::swap(&mut policy, &mut previous);
        if stable >= STABLE_SWEEPS {
            // Howard step: v <- the value of the (stable) greedy policy
            sweeps += evaluate_policy(op, &previous, &mut v, (tol * 1e-3).max(1e-300));
            stable = 0;
        }
    }
    Iterated {
        values: v,
        policy,
        iterations: k,
        sweeps,
        final_change: residual,
        converged,
    }
}

/// Sweeps with an unchanged greedy policy before a Howard step.
pub const STABLE_SWEEPS: u32 = 3;

/// Solves V = c_pi + gamma P_pi V for the fixed policy `policy`, in place.
///
/// The dependency graph (node -> interpolation vertices of its foot point) is split into
/// strongly connected components (iterative Tarjan); components are solved in dependency
/// order, so an acyclic part is solved exactly in one pass and only cycles (chattering in
/// the target, clamped boundary nodes) are iterated, by Gauss-Seidel until the change is
/// below `tol`. Returns the number of node updates divided by the node count (sweeps).
pub fn evaluate_policy<const D: usize>(
    op: &Operator<D>,
    policy: &[u16],
    v: &mut [f64],
    tol: f64,
) -> u64 {
    use rayon::prelude::*;
    let n = op.grid.len;
    // the dependency graph in compressed rows
    let rows: Vec<Vec<usize>> = (0..n)
        .into_par_iter()
        .map(|i| {
            let mut out = Vec::with_capacity(1 << D);
            op.dependencies(i, policy[i], &mut out);
            out
        })
        .collect();
    let mut start = Vec::with_capacity(n + 1);
    start.push(0usize);
    let mut edges = Vec::with_capacity(n * 4);
    for r in &rows {
        edges.extend_from_slice(r);
        start.push(edges.len());
    }
    drop(rows);
    // iterative Tarjan; components come out dependencies-first
    let unvisited = usize::MAX;
    let mut index = vec![unvisited; n];
    let mut low = vec![0usize; n];
    let mut on_stack = vec![false; n];
    let mut stack: Vec<usize> = Vec::new();
    let mut call: Vec<(usize, usize)> = Vec::new(); // (node, next edge position)
    let mut next_index = 0;
    let mut updates: u64 = 0;
    let mut comp: Vec<usize> = Vec::new();
    for root in 0..n {
        if index[root] != unvisited {
            continue;
        }
        index[root] = next_index;
        low[root] = next_index;
        next_index += 1;
        stack.push(root);
        on_stack[root] = true;
        call.push((root, start[root]));
        while let Some(&mut (node, ref mut pos)) = call.last_mut() {
            if *pos < start[node + 1] {
                let w = edges[*pos];
                *pos += 1;
                if index[w] == unvisited {
                    index[w] = next_index;
                    low[w] = next_index;
                    next_index += 1;
                    stack.push(w);
                    on_stack[w] = true;
                    call.push((w, start[w]));
                } else if on_stack[w] {
                    low[node] = low[node].min(index[w]);
                }
                continue;
            }
            call.pop();
            if let Some(&(parent, _)) = call.last() {
                low[parent] = low[parent].min(low[node]);
            }
            if low[node] == index[node] {
                comp.clear();
                while let Some(w) = stack.pop() {
                    on_stack[w] = false;
                    comp.push(w);
                    if w == node {
                        break;
                    }
                }
                let self_loop =
                    comp.len() == 1 && edges[start[node]..start[node + 1]].contains(&node);
                updates += solve_component(op, policy, v, &comp, tol, comp.len() > 1 || self_loop);
            }
        }
    }
    updates / n as u64
}

/// Gauss-Seidel on one strongly connected component until its change is below `tol`.
fn solve_component<const D: usize>(
    op: &Operator<D>,
    policy: &[u16],
    v: &mut [f64],
    comp: &[usize],
    tol: f64,
    cyclic: bool,
) -> u64 {
    let mut updates = 0u64;
    for _ in 0..100_000u32 {
        let mut change: f64 = 0.0;
        for &i in comp {
            let val = op.backup_action(v, i, policy[i]);
            change = change.max((val - v[i]).abs());
            v[i] = val;
        }
        updates += comp.len() as u64;
        // a singleton without a self-loop is exact after one update
        if change < tol || !cyclic {
            break;
        }
    }
    updates
}

/// K synchronous steps from `init` (V = 0 for the travel cost, R = l for the reach cost).
pub fn finite_horizon<const D: usize>(
    op: &Operator<D>,
    init: Vec<f64>,
    steps: u64,
    progress: Progress<'_>,
) -> Iterated {
    let n = op.grid.len;
    let (mut v, mut next, mut policy) = (init, vec![0.0; n], vec![0u16; n]);
    let mut change = 0.0;
    if let Some(l) = &op.gate {
        // the gated travel recursion and its reach companion R_0 = l
        let (mut r, mut next_r) = (l.clone(), vec![0.0; n]);
        for k in 0..steps {
            change = op.apply_gated(&v, &r, &mut next, &mut next_r, &mut policy);
            std::mem::swap(&mut v, &mut next);
            std::mem::swap(&mut r, &mut next_r);
            progress(k + 1, change);
        }
    } else {
        for k in 0..steps {
            change = op.apply(&v, &mut next, &mut policy);
            std::mem::swap(&mut v, &mut next);
            progress(k + 1, change);
        }
    }
    Iterated {
        values: v,
        policy,
        iterations: steps,
        sweeps: steps,
        final_change: change,
        converged: true,
    }
}
