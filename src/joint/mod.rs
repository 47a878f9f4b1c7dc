//! Joint stiffness and strength (seed paper section 4.1).
