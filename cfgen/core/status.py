"""The status codes of the generated NAME_step and NAME_output (NAME_OK, ...), one place for every
stage: the templates print them, the binding and the reference return them. Unsigned bits; a
sample is refused when any ERR_ bit is set."""

STATUS = {"OK": 0, "SATURATED": 1, "ERR_INPUT": 2, "ERR_GAIN": 4, "ERR_NONFINITE": 8, "ERR_U_RANGE": 16}
ERR_MASK = sum(v for k, v in STATUS.items() if k.startswith("ERR_"))
NOTES = {  # the one-line Doxygen comment of each status macro (details: the NAME_status comment)
    "OK": "a good sample.", "SATURATED": "a good sample, u clamped to the actuator limits.",
    "ERR_INPUT": "refused, an input is not finite or not plausible.",
    "ERR_GAIN": "refused, some |g_i(x)| is below the floor or not finite.",
    "ERR_NONFINITE": "refused, the computed u or next state is not finite.",
    "ERR_U_RANGE": "refused, the computed |u| exceeds the plausibility limit.",
}
