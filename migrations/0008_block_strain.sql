-- slopedem job store, schema 8: the mean strain of a deformable block (contract 1.1 §7,
-- `strain` of the result's blocks: exx, eyy, ezz, eyz, exz, exy): NULL for a rigid block, and
-- for jobs stored before this schema.

ALTER TABLE blocks ADD COLUMN exx REAL;
ALTER TABLE blocks ADD COLUMN eyy REAL;
ALTER TABLE blocks ADD COLUMN ezz REAL;
ALTER TABLE blocks ADD COLUMN eyz REAL;
ALTER TABLE blocks ADD COLUMN exz REAL;
ALTER TABLE blocks ADD COLUMN exy REAL;
