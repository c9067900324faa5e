"""Studies over the one closed loop: the paper's section-IV study, scenario files, the weld study."""
