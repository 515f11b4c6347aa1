//! Recording (capture issue).
