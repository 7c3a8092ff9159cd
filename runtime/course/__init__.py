"""The course (paper, sections 4.2 to 4.4): the linear model of a preset's loop for
design and analysis, the chain stages the course adds, and the lesson metrics."""
