//! Interval type-2 Takagi–Sugeno–Kang fuzzy systems (section 4 of the paper).
