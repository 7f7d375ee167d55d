//! Adam (Kingma & Ba) on the trainer's plain parameter vectors, and the soft target update.

use super::backprop::Params;

/// Adam's first and second moments, shaped like the parameters.
pub(super) struct Moments {
    pub(super) m: Params,
    pub(super) v: Params,
}

/// Every (parameter, gradient, m, v) slice quadruple, layer by layer, weights then biases.
fn slices<'a>(
    p: &'a mut Params,
    g: &'a Params,
    mo: &'a mut Moments,
) -> impl Iterator<Item = (&'a mut [f32], &'a [f32], &'a mut [f32], &'a mut [f32])> {
    p.layers
        .iter_mut()
        .zip(&g.layers)
        .zip(mo.m.layers.iter_mut().zip(mo.v.layers.iter_mut()))
        .flat_map(|((p, g), (m, v))| {
            [
                (&mut p.w[..], &g.w[..], &mut m.w[..], &mut v.w[..]),
                (&mut p.b[..], &g.b[..], &mut m.b[..], &mut v.b[..]),
            ]
        })
}

/// One Adam step at iteration `t` (1-based) with learning rate `lr`.
pub(super) fn adam_update(
    p: &mut Params,
    g: &Params,
    mo: &mut Moments,
    lr: f64,
    t: u64,
    [b1, b2, eps]: [f64; 3],
) {
    let ti = i32::try_from(t).unwrap_or(i32::MAX);
    // the scalars in f64, each rounded to f32 once (as candle's tensor-scalar ops do)
    let (d1, d2) = (1.0 - b1.powi(ti), 1.0 - b2.powi(ti));
    let [b1, ob1, b2, ob2, d1, d2, eps, lr] =
        [b1, 1.0 - b1, b2, 1.0 - b2, d1, d2, eps, lr].map(|v| v as f32);
    for (p, g, m, v) in slices(p, g, mo) {
        for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
            *m = b1 * *m + ob1 * g;
            *v = b2 * *v + ob2 * (g * g);
            // mhat / (sqrt(vhat) + eps), times lr
            *p -= (*m / d1) / ((*v / d2).sqrt() + eps) * lr;
        }
    }
}

/// target <- tau p + (1 - tau) target (tau = 1: a copy).
pub(super) fn soft_update(target: &mut Params, p: &Params, tau: f64) {
    let (a, b) = (tau as f32, (1.0 - tau) as f32);
    for (t, p) in target.zip_mut(p) {
        t.iter_mut().zip(p).for_each(|(t, &p)| *t = a * p + b * *t);
    }
}
