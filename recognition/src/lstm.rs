//! The LSTM baseline (RECOGNITION.md §4, the site's "cue based model"):
//! per-tick trajectory features into an LSTM (candle-nn, CPU), its last
//! hidden state decoded into the five types. Ungrounded: one answer per
//! video and target. Trained on episodes of random scenarios that are none
//! of the test scenarios; fold `(id − 1) mod folds = 0` of them is held out.

use std::collections::VecDeque;
use std::path::Path;

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::rnn::{LSTM, LSTMConfig, RNN, lstm};
use candle_nn::{Linear, Module, Optimizer, VarBuilder, VarMap};
use world::entity::Landmark;
use world::{Action, Cell, Goal, Layout, State};

use crate::protocol::LstmSettings;
use crate::stimuli::Rng;

/// Features per tick: per robot (target first) its position, its distances
/// to the three landmarks and two objects, and whether it stands next to
/// each goal's landmark; then whether each goal is satisfied.
pub const FEATURES: usize = 23;

/// Examples per gradient step.
pub const BATCH: usize = 32;

/// Gradients are scaled down to this global norm at most.
pub const CLIP_NORM: f64 = 1.0;

/// A failure of the tensor library, as one line.
fn tensor_error(e: candle_core::Error) -> String {
    format!("LSTM: {e}")
}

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

/// The classifier: LSTM 23 → hidden, linear hidden → 5.
pub struct Classifier {
    vars: VarMap,
    lstm: LSTM,
    out: Linear,
}

impl Classifier {
    /// Fresh weights, uniform in ±1/√hidden (PyTorch's rule), from `seed`.
    pub fn new(hidden: usize, seed: u64) -> Result<Classifier, String> {
        let vars = VarMap::new();
        let mut rng = Rng::new(seed);
        let bound = 1.0 / (hidden as f64).sqrt();
        let shapes: [(&str, Vec<usize>); 6] = [
            ("lstm.weight_ih_l0", vec![4 * hidden, FEATURES]),
            ("lstm.weight_hh_l0", vec![4 * hidden, hidden]),
            ("lstm.bias_ih_l0", vec![4 * hidden]),
            ("lstm.bias_hh_l0", vec![4 * hidden]),
            ("out.weight", vec![5, hidden]),
            ("out.bias", vec![5]),
        ];
        {
            let mut data = vars.data().lock().expect("the var map is not shared yet");
            for (name, shape) in shapes {
                let len: usize = shape.iter().product();
                let values: Vec<f32> = (0..len).map(|_| ((rng.unit() * 2.0 - 1.0) * bound) as f32).collect();
                let t = Tensor::from_vec(values, shape, &Device::Cpu).map_err(tensor_error)?;
                data.insert(name.to_string(), Var::from_tensor(&t).map_err(tensor_error)?);
            }
        }
        Classifier::over(vars, hidden)
    }

    fn over(vars: VarMap, hidden: usize) -> Result<Classifier, String> {
        let vb = VarBuilder::from_varmap(&vars, DType::F32, &Device::Cpu);
        let lstm = lstm(FEATURES, hidden, LSTMConfig::default(), vb.pp("lstm")).map_err(tensor_error)?;
        let out = candle_nn::linear(hidden, 5, vb.pp("out")).map_err(tensor_error)?;
        Ok(Classifier { vars, lstm, out })
    }

    /// Weights saved by [`Classifier::save`].
    pub fn load(path: &Path, hidden: usize) -> Result<Classifier, String> {
        // Loading sets the values of the variables the model is built over.
        let mut model = Classifier::new(hidden, 0)?;
        model
            .vars
            .load(path)
            .map_err(|e| format!("{}: not LSTM weights of hidden width {hidden}: {e}", path.display()))?;
        Ok(model)
    }

    /// Writes the weights as safetensors.
    pub fn save(&self, path: &Path) -> Result<(), String> {
        self.vars
            .save(path)
            .map_err(|e| format!("{}: cannot write the LSTM weights: {e}", path.display()))
    }

    /// The logits after every step of a padded batch `[B, L, 23]`: `[B, L, 5]`.
    fn logits_per_step(&self, input: &Tensor) -> candle_core::Result<Tensor> {
        let states = self.lstm.seq(input)?;
        let hidden = self.lstm.states_to_tensor(&states)?;
        self.out.forward(&hidden)
    }

    /// The softmax after each prefix `s_0..s_t` of one sequence, t = 0..len−1.
    pub fn predict(&self, steps: &[[f32; FEATURES]]) -> Result<Vec<[f64; 5]>, String> {
        let input = batch_tensor(&[steps]).map_err(tensor_error)?;
        let logits = self.logits_per_step(&input).map_err(tensor_error)?;
        let probs = candle_nn::ops::softmax_last_dim(&logits).map_err(tensor_error)?;
        let rows: Vec<Vec<Vec<f32>>> = probs.to_vec3().map_err(tensor_error)?;
        Ok(rows[0]
            .iter()
            .map(|r| {
                let row: [f64; 5] = std::array::from_fn(|i| f64::from(r[i]));
                let total: f64 = row.iter().sum();
                row.map(|x| x / total)
            })
            .collect())
    }

    /// The logits at each example's last step.
    fn logits(&self, examples: &[&Example]) -> candle_core::Result<Tensor> {
        let steps: Vec<&[[f32; FEATURES]]> = examples.iter().map(|e| e.steps.as_slice()).collect();
        let input = batch_tensor(&steps)?;
        let per_step = self.logits_per_step(&input)?;
        let longest = input.dim(1)?;
        let mut mask = vec![0f32; examples.len() * longest];
        for (b, e) in examples.iter().enumerate() {
            mask[b * longest + e.steps.len() - 1] = 1.0;
        }
        let mask = Tensor::from_vec(mask, (examples.len(), longest, 1), &Device::Cpu)?;
        per_step.broadcast_mul(&mask)?.sum(1)
    }

    /// Top-1 accuracy on `examples`.
    pub fn accuracy(&self, examples: &[Example]) -> Result<f64, String> {
        if examples.is_empty() {
            return Ok(f64::NAN);
        }
        let mut right = 0usize;
        for chunk in examples.chunks(256) {
            let refs: Vec<&Example> = chunk.iter().collect();
            let logits = self.logits(&refs).map_err(tensor_error)?;
            let best: Vec<u32> = logits.argmax(1).and_then(|t| t.to_vec1()).map_err(tensor_error)?;
            right += best.iter().zip(chunk).filter(|(b, e)| **b == e.label).count();
        }
        Ok(right as f64 / examples.len() as f64)
    }
}

/// Pads sequences with zeros into one `[B, L, 23]` tensor.
fn batch_tensor(sequences: &[&[[f32; FEATURES]]]) -> candle_core::Result<Tensor> {
    let longest = sequences.iter().map(|s| s.len()).max().unwrap_or(1);
    let mut data = vec![0f32; sequences.len() * longest * FEATURES];
    for (b, s) in sequences.iter().enumerate() {
        for (t, row) in s.iter().enumerate() {
            let at = (b * longest + t) * FEATURES;
            data[at..at + FEATURES].copy_from_slice(row);
        }
    }
    Tensor::from_vec(data, (sequences.len(), longest, FEATURES), &Device::Cpu)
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
) -> Result<Classifier, String> {
    let folds = settings.folds.max(1);
    let (held, trained): (Vec<Example>, Vec<Example>) = examples
        .iter()
        .cloned()
        .partition(|e| folds > 1 && (e.scenario - 1) % folds == 0);
    if trained.is_empty() {
        return Err("LSTM: no training examples (every scored slot fell in the held-out fold)".into());
    }
    let model = Classifier::new(settings.hidden, settings.seed)?;
    let mut vars: Vec<(String, Var)> = model
        .vars
        .data()
        .lock()
        .expect("the var map is not shared")
        .iter()
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    vars.sort_by(|a, b| a.0.cmp(&b.0));
    let vars: Vec<Var> = vars.into_iter().map(|(_, v)| v).collect();
    let params = candle_nn::ParamsAdamW {
        lr: settings.lr,
        weight_decay: 0.0,
        ..Default::default()
    };
    let mut adam = candle_nn::AdamW::new(vars.clone(), params).map_err(tensor_error)?;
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
            let mut step = || -> candle_core::Result<f64> {
                let logits = model.logits(&batch)?;
                let labels: Vec<u32> = batch.iter().map(|e| e.label).collect();
                let labels = Tensor::from_vec(labels, batch.len(), &Device::Cpu)?;
                let loss = candle_nn::loss::cross_entropy(&logits, &labels)?;
                let mut grads = loss.backward()?;
                let mut norm2 = 0.0;
                for v in &vars {
                    if let Some(g) = grads.get(v) {
                        norm2 += g.sqr()?.sum_all()?.to_scalar::<f32>()? as f64;
                    }
                }
                let norm = norm2.sqrt();
                if norm > CLIP_NORM {
                    for v in &vars {
                        if let Some(g) = grads.get(v) {
                            let scaled = (g * (CLIP_NORM / norm))?;
                            grads.insert(v, scaled);
                        }
                    }
                }
                adam.step(&grads)?;
                loss.to_scalar::<f32>().map(f64::from)
            };
            loss_sum += step().map_err(tensor_error)?;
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
