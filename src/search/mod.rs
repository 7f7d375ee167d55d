//! UNTRUSTED proof search of the producer side. Today: the LP dual vectors `hjrl check`
//! hands the checker (the sign witnesses and directions still live in the checker's crate,
//! until issue 14 turns them into certificate hints).

pub mod lp;
