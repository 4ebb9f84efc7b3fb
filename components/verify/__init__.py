"""Independent checks of the scheduler's output.

- :mod:`.validator` -- is a schedule (in seconds) valid for its pool?  Lists
  every violation; computes travel times itself.
- :mod:`.oracle`    -- an exact solver for small discretized problems, by
  enumerating orders; shares no timing code with the scheduler.

Nothing is re-exported here, so importing the validator does not pull in the
scheduler's modules (the oracle needs ``Problem``; the validator needs nothing).
"""
