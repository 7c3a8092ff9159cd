"""Design before a run: what turns a preset and a model into coefficients (the plant for
design, the discretisation the simulator shares, state feedback and observers, shapers,
robust synthesis, lifted ILC matrices, DOB and filter coefficients) and the loop model the
analysis and the lessons' predictions are built on. Nothing here runs per cycle."""
