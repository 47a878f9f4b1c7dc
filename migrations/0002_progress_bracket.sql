-- slopedem job store, schema 2: the current [stable, failed] bracket of a factor-of-safety
-- search, shown with the job's progress (NULL for dynamic runs and before the first round).

ALTER TABLE jobs ADD COLUMN progress_bracket_lo ANY
    CHECK (progress_bracket_lo IS NULL OR typeof(progress_bracket_lo) = 'real');
ALTER TABLE jobs ADD COLUMN progress_bracket_hi ANY
    CHECK (progress_bracket_hi IS NULL OR typeof(progress_bracket_hi) = 'real');
