//! The hand-written LSTM: its gradients match finite differences, it learns
//! a toy problem that needs its memory, and its weights saved and loaded
//! give the same answers (and a wrong file is refused, naming it).

use std::path::PathBuf;

use recognition::lstm::{Classifier, Example, FEATURES, train};
use recognition::protocol::LstmSettings;
use world::rng::Rng;

/// A sequence of `len` steps of features uniform in ±1.
fn random_steps(rng: &mut Rng, len: usize) -> Vec<[f32; FEATURES]> {
    (0..len)
        .map(|_| std::array::from_fn(|_| (rng.unit() * 2.0 - 1.0) as f32))
        .collect()
}

/// A file name in the temporary folder, unique to this process and `tag`.
fn temp_path(tag: &str) -> PathBuf {
    std::env::temp_dir().join(format!("lsmdp-lstm-{}-{tag}.safetensors", std::process::id()))
}

#[test]
fn gradients_match_central_differences() {
    let mut rng = Rng::new(11);
    let examples: Vec<Example> = (0..5u32)
        .map(|i| Example {
            scenario: i + 1,
            steps: random_steps(&mut rng, 1 + i as usize % 4),
            label: (i * 3) % 5,
        })
        .collect();
    let batch: Vec<&Example> = examples.iter().collect();
    let mut model = Classifier::new(3, 5).unwrap();
    // Larger weights than the initial ±1/√3 drive the gates off their linear middle.
    model.parameters_mut().iter_mut().for_each(|p| *p *= 2.0);
    let (_, analytic) = model.loss_and_gradients(&batch);
    assert_eq!(analytic.len(), 12 * 23 + 12 * 3 + 12 + 12 + 5 * 3 + 5);
    let mut worst: f64 = 0.0;
    for (k, &a) in analytic.iter().enumerate() {
        let p = model.parameters_mut()[k];
        let step = 1.0 / 16384.0;
        let (up, down) = (p + step, p - step);
        model.parameters_mut()[k] = up;
        let (loss_up, _) = model.loss_and_gradients(&batch);
        model.parameters_mut()[k] = down;
        let (loss_down, _) = model.loss_and_gradients(&batch);
        model.parameters_mut()[k] = p;
        // The loss is computed in f64 from the f32 weights: divide by the step they really took.
        let numeric = (loss_up - loss_down) / (f64::from(up) - f64::from(down));
        let relative = (a - numeric).abs() / a.abs().max(numeric.abs()).max(1e-6);
        worst = worst.max(relative);
        assert!(
            relative < 1e-5,
            "parameter {k}: analytic {a}, central difference {numeric}"
        );
    }
    eprintln!("gradient check: the largest relative error is {worst:.2e}");
}

#[test]
fn learns_a_sign_it_must_remember() {
    // The label is the sign of the first step's first feature; later steps are noise.
    let mut rng = Rng::new(21);
    let examples: Vec<Example> = (0..160u32)
        .map(|i| {
            let steps = random_steps(&mut rng, 1 + i as usize % 5);
            Example {
                scenario: i + 1,
                label: u32::from(steps[0][0] > 0.0),
                steps,
            }
        })
        .collect();
    let settings = LstmSettings {
        hidden: 8,
        epochs: 60,
        lr: 1e-2,
        seed: 1,
        folds: 1,
        train_scenarios: 0,
    };
    let mut curve = Vec::new();
    let model = train(&examples, &settings, 10, &mut |r| curve.push(r.clone())).unwrap();
    let last = curve.last().unwrap();
    eprintln!("toy problem: {last:?}");
    assert!(curve[0].loss > last.loss, "the loss falls: {curve:?}");
    assert!(last.train_accuracy >= 0.9, "{curve:?}");
    assert_eq!(model.accuracy(&examples).unwrap(), last.train_accuracy);
}

#[test]
fn saved_weights_load_back_to_the_same_predictions() {
    let examples: Vec<Example> = (0..12u32)
        .map(|i| Example {
            scenario: i + 1,
            steps: (0..=(i % 4) as usize)
                .map(|t| [(t as f32 + i as f32) / 20.0; FEATURES])
                .collect(),
            label: i % 5,
        })
        .collect();
    let settings = LstmSettings {
        hidden: 8,
        epochs: 2,
        lr: 1e-2,
        seed: 3,
        folds: 5,
        train_scenarios: 0,
    };
    let model = train(&examples, &settings, 1, &mut |_| {}).unwrap();
    let path = temp_path("roundtrip");
    model.save(&path).unwrap();
    let loaded = Classifier::load(&path, 8).unwrap();
    let _ = std::fs::remove_file(&path);
    let seq = &examples[7].steps;
    assert_eq!(model.predict(seq).unwrap(), loaded.predict(seq).unwrap());
    assert_ne!(
        Classifier::new(8, 0).unwrap().predict(seq).unwrap(),
        loaded.predict(seq).unwrap(),
        "loaded, not fresh"
    );
}

#[test]
fn a_wrong_file_is_refused_by_name() {
    let path = temp_path("wrong");
    let shown = path.display().to_string();
    Classifier::new(4, 0).unwrap().save(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();

    let other_width = Classifier::load(&path, 8).err().unwrap().to_string();
    assert!(
        other_width.contains(&shown) && other_width.contains("hidden width 8"),
        "{other_width}"
    );
    assert!(Classifier::load(&path, 4).is_ok());

    std::fs::write(&path, &bytes[..bytes.len() - 3]).unwrap();
    let truncated = Classifier::load(&path, 4).err().unwrap().to_string();
    assert!(
        truncated.contains(&shown) && truncated.contains("truncated"),
        "{truncated}"
    );

    std::fs::write(&path, b"{\"not\": \"safetensors\"}").unwrap();
    let not_safetensors = Classifier::load(&path, 4).err().unwrap().to_string();
    assert!(not_safetensors.contains(&shown), "{not_safetensors}");

    let _ = std::fs::remove_file(&path);
    let missing = Classifier::load(&path, 4).err().unwrap().to_string();
    assert!(missing.contains(&shown), "{missing}");
    for e in [other_width, truncated, not_safetensors, missing] {
        assert!(!e.contains('\n'), "one line: {e}");
    }
}
