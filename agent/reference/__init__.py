"""Plain-Python, one-trial references of the batched kernels: ALEC's goal system
(`goals.GoalReference`), EB's (`eb.EmotionReference`) and the rule system
(`rules.ScalarRuleSystem`). Written for reading, not for speed: the tests compare the kernels with
them step by step, and the benchmark's naive baseline (`lab.bench`) runs them."""
