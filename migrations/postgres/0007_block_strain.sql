-- slopedem job store, schema 7: the mean strain of a deformable block (contract 1.1 §7,
-- `strain` of the result's blocks: exx, eyy, ezz, eyz, exz, exy): NULL for a rigid block, and
-- for jobs stored before this schema.

ALTER TABLE blocks ADD COLUMN exx DOUBLE PRECISION;
ALTER TABLE blocks ADD COLUMN eyy DOUBLE PRECISION;
ALTER TABLE blocks ADD COLUMN ezz DOUBLE PRECISION;
ALTER TABLE blocks ADD COLUMN eyz DOUBLE PRECISION;
ALTER TABLE blocks ADD COLUMN exz DOUBLE PRECISION;
ALTER TABLE blocks ADD COLUMN exy DOUBLE PRECISION;
