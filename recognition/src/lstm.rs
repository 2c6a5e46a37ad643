//! The LSTM baseline (RECOGNITION.md §4, the site's "cue based model"):
//! per-tick trajectory features into an LSTM (written out by hand, CPU),
//! its last hidden state decoded into the five types. Ungrounded: one
//! answer per video and target. Trained on episodes of random scenarios
//! that are none of the test scenarios; fold `(id − 1) mod folds = 0` of
//! them is held out.

mod adam;
mod net;
mod safetensors;

use std::collections::VecDeque;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use world::entity::Landmark;
use world::{Action, Cell, Goal, Layout, State};

use crate::protocol::LstmSettings;
use net::{CLASSES, Parts};
pub use safetensors::{FormatProblem, SafetensorsError};
use world::rng::Rng;

/// Features per tick: per robot (target first) its position, its distances
/// to the three landmarks and two objects, and whether it stands next to
/// each goal's landmark; then whether each goal is satisfied.
pub const FEATURES: usize = 23;

/// Examples per gradient step.
pub const BATCH: usize = 32;

/// Gradients are scaled down to this global norm at most.
pub const CLIP_NORM: f64 = 1.0;

/// Shortest robot paths on a layout (landmarks are walls, objects ignored).
pub struct Paths {
    distance: Vec<Vec<Option<u16>>>,
    longest: u16,
}

impl Paths {
    /// All-pairs breadth-first distances of `layout`.
    pub fn new(layout: &Layout) -> Paths {
        let n = layout.cells();
        let free = |c: Cell| layout.landmark_at(c).is_none();
        let distance: Vec<Vec<Option<u16>>> = (0..n)
            .map(|from| {
                let mut d = vec![None; n];
                let start = Cell(from as u8);
                if !free(start) {
                    return d;
                }
                d[from] = Some(0);
                let mut queue = VecDeque::from([start]);
                while let Some(c) = queue.pop_front() {
                    let next = d[c.index()].expect("queued cells are reached") + 1;
                    for a in &Action::ALL[1..] {
                        if let Some(to) = layout.neighbour(c, *a).filter(|&to| free(to))
                            && d[to.index()].is_none()
                        {
                            d[to.index()] = Some(next);
                            queue.push_back(to);
                        }
                    }
                }
                d
            })
            .collect();
        let longest = distance.iter().flatten().flatten().copied().max().unwrap_or(1).max(1);
        Paths { distance, longest }
    }

    /// Steps from `from` to `to` (to a landmark: to a cell next to it), ÷ the
    /// longest finite distance; 1 when unreachable.
    fn scaled(&self, layout: &Layout, from: Cell, to: Cell) -> f32 {
        let targets: Vec<Cell> = if layout.landmark_at(to).is_some() {
            Action::ALL[1..]
                .iter()
                .filter_map(|&a| layout.neighbour(to, a))
                .collect()
        } else {
            vec![to]
        };
        targets
            .iter()
            .filter_map(|t| self.distance[from.index()][t.index()])
            .min()
            .map_or(1.0, |d| f32::from(d) / f32::from(self.longest))
    }
}

/// The features of state `s` with `target` first.
pub fn features(layout: &Layout, paths: &Paths, s: &State, target: usize) -> [f32; FEATURES] {
    let mut f = [0.0; FEATURES];
    let (w, h) = (
        f32::from(layout.width() - 1).max(1.0),
        f32::from(layout.height() - 1).max(1.0),
    );
    let places = [
        layout.landmark(Landmark::Tree),
        layout.landmark(Landmark::Fire),
        layout.landmark(Landmark::Saw),
        s.objects[0],
        s.objects[1],
    ];
    for (slot, robot) in [target, 1 - target].into_iter().enumerate() {
        let at = s.robots[robot];
        let (x, y) = layout.xy(at);
        let base = slot * 10;
        f[base] = f32::from(x) / w;
        f[base + 1] = f32::from(y) / h;
        for (i, &p) in places.iter().enumerate() {
            f[base + 2 + i] = paths.scaled(layout, at, p);
        }
        for (i, g) in Goal::ALL.iter().enumerate() {
            f[base + 7 + i] = f32::from(u8::from(layout.adjacent(at, layout.landmark(g.landmark()))));
        }
    }
    for (i, g) in Goal::ALL.iter().enumerate() {
        f[20 + i] = f32::from(u8::from(g.is_satisfied(layout, s)));
    }
    f
}

/// One training sequence: features of `s_0..s_t` and the true type.
#[derive(Clone, Debug)]
pub struct Example {
    /// The training scenario's id (for the split rule).
    pub scenario: u32,
    /// One feature row per state.
    pub steps: Vec<[f32; FEATURES]>,
    /// The index of the true type in [`crate::protocol::TYPES`].
    pub label: u32,
}

/// Why the LSTM could not be made, read, saved or trained.
#[derive(Debug, thiserror::Error)]
pub enum LstmError {
    /// A hidden width of 0, which has no weights.
    #[error("LSTM: a hidden width of 0")]
    NoHidden,
    /// A weights file that is not a safetensors file.
    #[error(transparent)]
    File(#[from] SafetensorsError),
    /// A safetensors file without a tensor the classifier needs.
    #[error("{}: not LSTM weights of hidden width {hidden}: no tensor {name}", .path.display())]
    MissingTensor {
        /// The file.
        path: PathBuf,
        /// The hidden width asked for.
        hidden: usize,
        /// The tensor.
        name: &'static str,
    },
    /// A tensor of another shape than the hidden width's.
    #[error(
        "{}: not LSTM weights of hidden width {hidden}: {name} has shape {found:?}, not {expected:?}",
        .path.display()
    )]
    TensorShape {
        /// The file.
        path: PathBuf,
        /// The hidden width asked for.
        hidden: usize,
        /// The tensor.
        name: &'static str,
        /// Its shape in the file.
        found: Vec<usize>,
        /// The shape it should have.
        expected: Vec<usize>,
    },
    /// A tensor the classifier does not have.
    #[error("{}: not LSTM weights of hidden width {hidden}: an unknown tensor {name}", .path.display())]
    UnknownTensor {
        /// The file.
        path: PathBuf,
        /// The hidden width asked for.
        hidden: usize,
        /// The tensor.
        name: String,
    },
    /// The weights cannot be written.
    #[error("{}: cannot write the LSTM weights: {error}", .path.display())]
    Save {
        /// The file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// A training example whose label is none of the types.
    #[error("LSTM: label {label} is not one of the {CLASSES} types")]
    Label {
        /// The label.
        label: u32,
    },
    /// Nothing to train on once the held-out fold is set aside.
    #[error("LSTM: no training examples (every scored slot fell in the held-out fold)")]
    NoTraining,
}

impl LstmError {
    /// Whether the error comes of the input (a protocol's settings, a
    /// weights file that is not this protocol's) rather than of a failure
    /// (a write, or examples the experiment made wrong).
    pub fn is_bad_input(&self) -> bool {
        match self {
            LstmError::NoHidden
            | LstmError::File(_)
            | LstmError::MissingTensor { .. }
            | LstmError::TensorShape { .. }
            | LstmError::UnknownTensor { .. }
            | LstmError::NoTraining => true,
            LstmError::Save { .. } | LstmError::Label { .. } => false,
        }
    }
}

/// The classifier: LSTM 23 → hidden, linear hidden → 5, its parameters
/// flat in the order of [`Classifier::parameters_mut`].
pub struct Classifier {
    hidden: usize,
    params: Vec<f32>,
}

impl Classifier {
    /// Fresh weights, uniform in ±1/√hidden (PyTorch's rule), from `seed`.
    pub fn new(hidden: usize, seed: u64) -> Result<Classifier, LstmError> {
        if hidden == 0 {
            return Err(LstmError::NoHidden);
        }
        let mut rng = Rng::new(seed);
        let bound = 1.0 / (hidden as f64).sqrt();
        let len = net::tensors(hidden)
            .iter()
            .map(|(_, shape)| shape.iter().product::<usize>())
            .sum();
        let params = (0..len).map(|_| ((rng.unit() * 2.0 - 1.0) * bound) as f32).collect();
        Ok(Classifier { hidden, params })
    }

    /// Weights saved by [`Classifier::save`] for hidden width `hidden`.
    pub fn load(path: &Path, hidden: usize) -> Result<Classifier, LstmError> {
        let mut found = safetensors::read(path)?;
        let mut params = Vec::new();
        for (name, shape) in net::tensors(hidden) {
            let at = found
                .iter()
                .position(|t| t.name == name)
                .ok_or_else(|| LstmError::MissingTensor {
                    path: path.to_path_buf(),
                    hidden,
                    name,
                })?;
            let tensor = found.swap_remove(at);
            if tensor.shape != shape {
                return Err(LstmError::TensorShape {
                    path: path.to_path_buf(),
                    hidden,
                    name,
                    found: tensor.shape,
                    expected: shape,
                });
            }
            params.extend(tensor.data);
        }
        if let Some(extra) = found.first() {
            return Err(LstmError::UnknownTensor {
                path: path.to_path_buf(),
                hidden,
                name: extra.name.clone(),
            });
        }
        Ok(Classifier { hidden, params })
    }

    /// Writes the weights as safetensors.
    pub fn save(&self, path: &Path) -> Result<(), LstmError> {
        let mut rest = self.params.as_slice();
        let tensors = net::tensors(self.hidden);
        let parts: Vec<(&str, &[usize], &[f32])> = tensors
            .iter()
            .map(|(name, shape)| {
                let (data, tail) = rest.split_at(shape.iter().product());
                rest = tail;
                (*name, shape.as_slice(), data)
            })
            .collect();
        safetensors::write(path, &parts).map_err(|error| LstmError::Save {
            path: path.to_path_buf(),
            error,
        })
    }

    /// The parameters, flat: the tensors of the weights file (`lstm.weight_ih_l0`
    /// `[4H, 23]`, `lstm.weight_hh_l0` `[4H, H]`, `lstm.bias_ih_l0` `[4H]`,
    /// `lstm.bias_hh_l0` `[4H]`, `out.weight` `[5, H]`, `out.bias` `[5]`;
    /// gates in PyTorch's order i, f, g, o) one after another, row-major.
    /// Writable so that a test can check [`Classifier::loss_and_gradients`]
    /// against finite differences.
    pub fn parameters_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }

    /// The weights in f64, which the arithmetic runs in.
    fn weights(&self) -> Vec<f64> {
        self.params.iter().map(|&p| f64::from(p)).collect()
    }

    /// The softmax after each prefix `s_0..s_t` of one sequence, t = 0..len−1.
    pub fn predict(&self, steps: &[[f32; FEATURES]]) -> Result<Vec<[f64; 5]>, LstmError> {
        let weights = self.weights();
        let w = Parts::of(&weights, self.hidden);
        let trace = net::forward(&w, self.hidden, steps);
        Ok((1..=steps.len())
            .map(|t| log_softmax(&net::logits(&w, trace.state(t))).map(f64::exp))
            .collect())
    }

    /// Top-1 accuracy on `examples` (by the logits at each one's last step).
    pub fn accuracy(&self, examples: &[Example]) -> Result<f64, LstmError> {
        if examples.is_empty() {
            return Ok(f64::NAN);
        }
        let weights = self.weights();
        let w = Parts::of(&weights, self.hidden);
        let right = examples
            .par_iter()
            .filter(|e| {
                let trace = net::forward(&w, self.hidden, &e.steps);
                let logits = net::logits(&w, trace.state(e.steps.len()));
                // The first of equal maxima.
                let best = (0..CLASSES).fold(0, |b, k| if logits[k] > logits[b] { k } else { b });
                best == e.label as usize
            })
            .count();
        Ok(right as f64 / examples.len() as f64)
    }

    /// The training loss on `batch` — the mean cross-entropy of the logits
    /// at each example's last step (labels below 5) — and its gradient by
    /// [`Classifier::parameters_mut`], backpropagated through time. What
    /// [`train`] descends; public for the gradient check.
    pub fn loss_and_gradients(&self, batch: &[&Example]) -> (f64, Vec<f64>) {
        let weights = self.weights();
        let w = Parts::of(&weights, self.hidden);
        let scale = 1.0 / batch.len().max(1) as f64;
        // Per example in parallel, summed in batch order: the same bits for any thread count.
        let each: Vec<(f64, Vec<f64>)> = batch
            .par_iter()
            .map(|e| {
                let trace = net::forward(&w, self.hidden, &e.steps);
                let logits = net::logits(&w, trace.state(e.steps.len()));
                let log_p = log_softmax(&logits);
                let label = e.label as usize;
                // d(−log p_label)/d logits = p − onehot(label), ÷ the batch size for the mean.
                let mut d_logits = log_p.map(f64::exp);
                d_logits[label] -= 1.0;
                let d_logits = d_logits.map(|d| d * scale);
                let mut grad = vec![0.0; weights.len()];
                net::backward(
                    &w,
                    &trace,
                    &e.steps,
                    &d_logits,
                    &mut Parts::of_mut(&mut grad, self.hidden),
                );
                (-log_p[label], grad)
            })
            .collect();
        let mut loss = 0.0;
        let mut grad = vec![0.0; weights.len()];
        for (l, g) in each {
            loss += l * scale;
            grad.iter_mut().zip(g).for_each(|(a, b)| *a += b);
        }
        (loss, grad)
    }
}

/// The log of the softmax of `logits`, without overflow.
fn log_softmax(logits: &[f64; CLASSES]) -> [f64; CLASSES] {
    let top = logits.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let log_total = logits.iter().map(|x| (x - top).exp()).sum::<f64>().ln() + top;
    logits.map(|x| x - log_total)
}

/// One line of the training curve.
#[derive(Clone, Debug, PartialEq)]
pub struct EpochReport {
    /// The epoch, from 1.
    pub epoch: usize,
    /// Mean cross-entropy over the epoch's batches.
    pub loss: f64,
    /// Top-1 accuracy on the training folds.
    pub train_accuracy: f64,
    /// Top-1 accuracy on the held-out fold.
    pub held_out_accuracy: f64,
}

/// Trains a classifier on `examples`: fold `(scenario − 1) mod folds = 0`
/// held out, Adam, cross-entropy, batches of [`BATCH`] shuffled by the seed,
/// gradients clipped to [`CLIP_NORM`]. `report` gets the curve every
/// `every` epochs and at the last.
pub fn train(
    examples: &[Example],
    settings: &LstmSettings,
    every: usize,
    report: &mut dyn FnMut(&EpochReport),
) -> Result<Classifier, LstmError> {
    if let Some(e) = examples.iter().find(|e| e.label as usize >= CLASSES) {
        return Err(LstmError::Label { label: e.label });
    }
    let folds = settings.folds.max(1);
    let (held, trained): (Vec<Example>, Vec<Example>) = examples
        .iter()
        .cloned()
        .partition(|e| folds > 1 && (e.scenario - 1) % folds == 0);
    if trained.is_empty() {
        return Err(LstmError::NoTraining);
    }
    let mut model = Classifier::new(settings.hidden, settings.seed)?;
    let mut adam = adam::Adam::new(model.params.len(), settings.lr);
    let mut rng = Rng::new(settings.seed ^ 0x5348_5546);
    let mut order: Vec<usize> = (0..trained.len()).collect();
    for epoch in 1..=settings.epochs {
        for i in (1..order.len()).rev() {
            order.swap(i, rng.below(i + 1));
        }
        let mut loss_sum = 0.0;
        let mut batches = 0usize;
        for chunk in order.chunks(BATCH) {
            let batch: Vec<&Example> = chunk.iter().map(|&i| &trained[i]).collect();
            let (loss, mut grad) = model.loss_and_gradients(&batch);
            let norm = grad.iter().map(|g| g * g).sum::<f64>().sqrt();
            if norm > CLIP_NORM {
                grad.iter_mut().for_each(|g| *g *= CLIP_NORM / norm);
            }
            adam.step(&mut model.params, &grad);
            loss_sum += loss;
            batches += 1;
        }
        if epoch % every.max(1) == 0 || epoch == settings.epochs {
            report(&EpochReport {
                epoch,
                loss: loss_sum / batches as f64,
                train_accuracy: model.accuracy(&trained)?,
                held_out_accuracy: model.accuracy(&held)?,
            });
        }
    }
    Ok(model)
}
