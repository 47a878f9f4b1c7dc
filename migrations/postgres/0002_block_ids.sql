-- slopedem job store (PostgreSQL), schema 2: the ids of a scene's explicit blocks, in order,
-- as a JSON array, stored at submit so that the slide flags of a job not yet done can be
-- listed without parsing its stored scene again (NULL for the slope form), as SQLite's
-- schema 3.

ALTER TABLE jobs ADD COLUMN block_ids TEXT;
