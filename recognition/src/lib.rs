//! The paper's recognition experiment (Table 1; `RECOGNITION.md` in the
//! project's shared folder): episodes of the 180 scenarios played by the
//! planner, three observers that name the interactions they watch (the LSMDP's
//! own belief model, flat inverse planning, an LSTM), and their scoring
//! against the scenarios' truth, written as records, a summary, tables and
//! plots. The `lsmdp eval recognition` command drives it.

pub mod experiment;
pub mod lstm;
pub mod observe;
pub mod plot;
pub mod protocol;
pub mod record;
pub mod report;
pub mod score;
pub mod stimuli;
pub mod summary;
