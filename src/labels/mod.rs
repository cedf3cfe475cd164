//! The operator's labels, below both the review UI that writes them and the reports that read
//! them: the append-only journal next to each log ([`journal`]) and what labels and recorded
//! outcomes come to per class and scenario ([`summary`]).

pub mod journal;
pub mod summary;
