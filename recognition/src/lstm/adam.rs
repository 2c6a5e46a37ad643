//! Adam (Kingma and Ba): β₁ 0.9, β₂ 0.999, ε 1e-8, bias-corrected, no
//! weight decay; moments in f64 over f32 parameters.

const BETA1: f64 = 0.9;
const BETA2: f64 = 0.999;
const EPSILON: f64 = 1e-8;

/// The optimiser's state for one flat parameter vector.
pub struct Adam {
    lr: f64,
    steps: i32,
    m: Vec<f64>,
    v: Vec<f64>,
}

impl Adam {
    /// Fresh moments for `len` parameters, learning rate `lr`.
    pub fn new(len: usize, lr: f64) -> Adam {
        Adam {
            lr,
            steps: 0,
            m: vec![0.0; len],
            v: vec![0.0; len],
        }
    }

    /// One step of `params` down `grad`.
    pub fn step(&mut self, params: &mut [f32], grad: &[f64]) {
        self.steps += 1;
        let m_scale = 1.0 / (1.0 - BETA1.powi(self.steps));
        let v_scale = 1.0 / (1.0 - BETA2.powi(self.steps));
        for (((p, &g), m), v) in params.iter_mut().zip(grad).zip(&mut self.m).zip(&mut self.v) {
            *m = BETA1 * *m + (1.0 - BETA1) * g;
            *v = BETA2 * *v + (1.0 - BETA2) * g * g;
            let update = self.lr * (*m * m_scale) / ((*v * v_scale).sqrt() + EPSILON);
            *p = (f64::from(*p) - update) as f32;
        }
    }
}
