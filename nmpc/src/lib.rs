//! NMPC (thesis 6.2, 6.3). Filled by the NMPC work.
