//! TRUSTED: the checker (see proofs-notes/).
