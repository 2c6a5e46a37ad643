//! `world::record::WholeRecord::parse` and `world::record::comparable`: a
//! record accepted numbers its ticks from 0 and covers whole lines only; its
//! lines parse for `comparable` too; and written out again line by line (as
//! `RecordWriter` does) it reads back the same, floats to a few ulps (see
//! `lsmdp_fuzz::json_close`), unless a number in it is not finite (JSON has
//! no such numbers: serde_json writes them as `null`).

#![no_main]

use libfuzzer_sys::fuzz_target;
use lsmdp_fuzz::{json_close, text};
use serde_json::to_value;
use world::record::{WholeRecord, comparable};

fuzz_target!(|data: &[u8]| {
    let Some(text) = text(data) else { return };
    let compared = comparable(text);
    let record = match WholeRecord::parse(text, "record.jsonl") {
        Ok(Some(record)) => record,
        Ok(None) => return assert!(!text.contains('\n')),
        Err(e) => return assert!(e.to_string().starts_with("record.jsonl:"), "{e}"),
    };
    assert!(record.bytes <= text.len() && text[..record.bytes].ends_with('\n'));
    assert!(!text[record.bytes..].contains('\n'), "a whole line left out");
    for (k, tick) in record.ticks.iter().enumerate() {
        assert_eq!(tick.tick as usize, k);
    }
    if record.bytes == text.len() {
        let lines = compared.expect("the lines of a whole record are record lines for comparable too");
        assert_eq!(lines.len(), record.ticks.len() + 1);
    }

    let mut again = serde_json::to_string(&record.header).unwrap() + "\n";
    for tick in &record.ticks {
        again += &(serde_json::to_string(tick).unwrap() + "\n");
    }
    match WholeRecord::parse(&again, "again.jsonl") {
        Ok(Some(back)) => {
            let header = (to_value(&back.header).unwrap(), to_value(&record.header).unwrap());
            assert!(
                json_close(&header.0, &header.1),
                "the header does not round-trip: {header:?}"
            );
            let ticks = (to_value(&back.ticks).unwrap(), to_value(&record.ticks).unwrap());
            assert!(json_close(&ticks.0, &ticks.1), "the ticks do not round-trip: {ticks:?}");
            assert_eq!(back.bytes, again.len());
        }
        other => assert!(
            !finite(&record),
            "a record of finite numbers written out again does not read back: {:?}",
            other.err()
        ),
    }
});

/// Whether every float in the record is finite.
fn finite(r: &WholeRecord) -> bool {
    let p = &r.header.parameters;
    let header = [p.gamma, p.beta, p.move_cost, p.tol].iter().all(|x| x.is_finite()) && p.prune_threshold.is_finite();
    let beliefs = r.ticks.iter().flat_map(|t| t.beliefs.iter().flatten()).all(|b| {
        b.goals
            .values()
            .chain(b.interactions.values().flat_map(|m| m.values()))
            .all(|x| x.is_finite())
    });
    header && beliefs
}
