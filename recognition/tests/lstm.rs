//! The LSTM's weights saved and loaded give the same answers.

use recognition::lstm::{Classifier, Example, FEATURES, train};
use recognition::protocol::LstmSettings;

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
    let path = std::env::temp_dir().join(format!("lsmdp-lstm-{}.safetensors", std::process::id()));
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
