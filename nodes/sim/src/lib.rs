//! sim: closed-loop office simulator (see README).
