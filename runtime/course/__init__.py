"""The course's lessons (paper, sections 4.2 to 4.4): what each lab measures from the
recorded signals and what the loop model predicts beside it (the summary's `lesson`
metrics). The designs they judge live in runtime/design/, the chain in runtime/stages.py."""
