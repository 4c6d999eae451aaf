//! The chapter-4 simulator: rings and whole scans of a known pipe.
