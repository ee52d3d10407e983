//! The C ABI (`include/lhmm.h`): conversion, validation and status codes only.
