//! The classifier's arithmetic, by hand: a single-layer LSTM (PyTorch's
//! gate order i, f, g, o; zero initial state) and a linear read-out of its
//! hidden state, forward and backward through time. Weights are stored in
//! f32, the arithmetic runs in f64.

use super::FEATURES;

/// The output classes (the five types).
pub const CLASSES: usize = 5;

/// The parameter tensors, in the order they are drawn, laid out flat and
/// stored in files: name and shape for hidden width `hidden`.
pub fn tensors(hidden: usize) -> [(&'static str, Vec<usize>); 6] {
    [
        ("lstm.weight_ih_l0", vec![4 * hidden, FEATURES]),
        ("lstm.weight_hh_l0", vec![4 * hidden, hidden]),
        ("lstm.bias_ih_l0", vec![4 * hidden]),
        ("lstm.bias_hh_l0", vec![4 * hidden]),
        ("out.weight", vec![CLASSES, hidden]),
        ("out.bias", vec![CLASSES]),
    ]
}

/// The parameters of hidden width `hidden`, split out of one flat vector
/// (of weights, or of their gradients) laid out as [`tensors`].
pub struct Parts<T> {
    /// `[4H, FEATURES]`, row-major.
    pub w_ih: T,
    /// `[4H, H]`, row-major.
    pub w_hh: T,
    /// `[4H]`.
    pub b_ih: T,
    /// `[4H]`.
    pub b_hh: T,
    /// `[5, H]`, row-major.
    pub w_out: T,
    /// `[5]`.
    pub b_out: T,
}

impl<'a> Parts<&'a [f64]> {
    /// The parts of `flat`.
    pub fn of(flat: &'a [f64], hidden: usize) -> Self {
        let (w_ih, rest) = flat.split_at(4 * hidden * FEATURES);
        let (w_hh, rest) = rest.split_at(4 * hidden * hidden);
        let (b_ih, rest) = rest.split_at(4 * hidden);
        let (b_hh, rest) = rest.split_at(4 * hidden);
        let (w_out, b_out) = rest.split_at(CLASSES * hidden);
        Parts {
            w_ih,
            w_hh,
            b_ih,
            b_hh,
            w_out,
            b_out,
        }
    }
}

impl<'a> Parts<&'a mut [f64]> {
    /// The parts of `flat`, writable.
    pub fn of_mut(flat: &'a mut [f64], hidden: usize) -> Self {
        let (w_ih, rest) = flat.split_at_mut(4 * hidden * FEATURES);
        let (w_hh, rest) = rest.split_at_mut(4 * hidden * hidden);
        let (b_ih, rest) = rest.split_at_mut(4 * hidden);
        let (b_hh, rest) = rest.split_at_mut(4 * hidden);
        let (w_out, b_out) = rest.split_at_mut(CLASSES * hidden);
        Parts {
            w_ih,
            w_hh,
            b_ih,
            b_hh,
            w_out,
            b_out,
        }
    }
}

/// What the forward pass keeps for the backward one.
pub struct Trace {
    hidden: usize,
    /// Per step the activated gates `i, f, g, o`, `4H` each.
    gates: Vec<f64>,
    /// The cell states `c_0..c_T`, `H` each; `c_0 = 0`.
    cells: Vec<f64>,
    /// The hidden states `h_0..h_T`, `H` each; `h_0 = 0`.
    states: Vec<f64>,
}

impl Trace {
    /// The hidden state after step `t` (1-based; `h_0` is the zero state).
    pub fn state(&self, t: usize) -> &[f64] {
        &self.states[t * self.hidden..(t + 1) * self.hidden]
    }
}

/// The logistic function.
fn sigmoid(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

/// Runs the LSTM over `steps` from the zero state.
pub fn forward(w: &Parts<&[f64]>, hidden: usize, steps: &[[f32; FEATURES]]) -> Trace {
    let h4 = 4 * hidden;
    let mut trace = Trace {
        hidden,
        gates: vec![0.0; steps.len() * h4],
        cells: vec![0.0; (steps.len() + 1) * hidden],
        states: vec![0.0; (steps.len() + 1) * hidden],
    };
    for (t, x) in steps.iter().enumerate() {
        let h_prev = &trace.states[t * hidden..(t + 1) * hidden];
        let z = &mut trace.gates[t * h4..(t + 1) * h4];
        for (r, z) in z.iter_mut().enumerate() {
            let from_x: f64 = w.w_ih[r * FEATURES..(r + 1) * FEATURES]
                .iter()
                .zip(x)
                .map(|(a, &b)| a * f64::from(b))
                .sum();
            let from_h: f64 = w.w_hh[r * hidden..(r + 1) * hidden]
                .iter()
                .zip(h_prev)
                .map(|(a, b)| a * b)
                .sum();
            let pre = from_x + from_h + w.b_ih[r] + w.b_hh[r];
            // Rows 2H..3H are the cell candidate g (tanh); the rest are sigmoid gates.
            *z = if (2 * hidden..3 * hidden).contains(&r) {
                pre.tanh()
            } else {
                sigmoid(pre)
            };
        }
        for j in 0..hidden {
            let (i, f, g, o) = (z[j], z[hidden + j], z[2 * hidden + j], z[3 * hidden + j]);
            let c = f * trace.cells[t * hidden + j] + i * g;
            trace.cells[(t + 1) * hidden + j] = c;
            trace.states[(t + 1) * hidden + j] = o * c.tanh();
        }
    }
    trace
}

/// The read-out's logits of hidden state `h`.
pub fn logits(w: &Parts<&[f64]>, h: &[f64]) -> [f64; CLASSES] {
    std::array::from_fn(|k| {
        let row = &w.w_out[k * h.len()..(k + 1) * h.len()];
        w.b_out[k] + row.iter().zip(h).map(|(a, b)| a * b).sum::<f64>()
    })
}

/// Adds to `grad` the gradient of a loss whose gradient by the logits of
/// the last state of `trace` (the forward pass over `steps`) is
/// `d_logits`, back through every step.
pub fn backward(
    w: &Parts<&[f64]>,
    trace: &Trace,
    steps: &[[f32; FEATURES]],
    d_logits: &[f64; CLASSES],
    grad: &mut Parts<&mut [f64]>,
) {
    let hidden = trace.hidden;
    let h4 = 4 * hidden;
    let last = steps.len();
    let mut dh = vec![0.0; hidden];
    for (k, &d) in d_logits.iter().enumerate() {
        grad.b_out[k] += d;
        let row = k * hidden..(k + 1) * hidden;
        for ((g, &h), (dh, &wk)) in grad.w_out[row.clone()]
            .iter_mut()
            .zip(trace.state(last))
            .zip(dh.iter_mut().zip(&w.w_out[row]))
        {
            *g += d * h;
            *dh += d * wk;
        }
    }
    let mut dc = vec![0.0; hidden];
    let mut dz = vec![0.0; h4];
    for t in (0..last).rev() {
        let z = &trace.gates[t * h4..(t + 1) * h4];
        let c_prev = &trace.cells[t * hidden..(t + 1) * hidden];
        let c = &trace.cells[(t + 1) * hidden..(t + 2) * hidden];
        for j in 0..hidden {
            let (i, f, g, o) = (z[j], z[hidden + j], z[2 * hidden + j], z[3 * hidden + j]);
            let tc = c[j].tanh();
            dc[j] += dh[j] * o * (1.0 - tc * tc);
            dz[j] = dc[j] * g * i * (1.0 - i);
            dz[hidden + j] = dc[j] * c_prev[j] * f * (1.0 - f);
            dz[2 * hidden + j] = dc[j] * i * (1.0 - g * g);
            dz[3 * hidden + j] = dh[j] * tc * o * (1.0 - o);
            dc[j] *= f;
        }
        let h_prev = trace.state(t);
        dh.fill(0.0);
        for (r, &d) in dz.iter().enumerate() {
            grad.b_ih[r] += d;
            grad.b_hh[r] += d;
            for (g, &x) in grad.w_ih[r * FEATURES..(r + 1) * FEATURES].iter_mut().zip(&steps[t]) {
                *g += d * f64::from(x);
            }
            let row = r * hidden..(r + 1) * hidden;
            for ((g, &hp), (dh, &wr)) in grad.w_hh[row.clone()]
                .iter_mut()
                .zip(h_prev)
                .zip(dh.iter_mut().zip(&w.w_hh[row]))
            {
                *g += d * hp;
                *dh += d * wr;
            }
        }
    }
}
