"""``opportune bench soak``: a fleet for days of random mornings at a high speed (issue 25).

- :mod:`.plan`    -- pure: the mornings one after another, the kills, the full disk
- :mod:`.holders` -- pure: a fleet task held by two robots at once
- :mod:`.probe`   -- each process's RSS, open files and threads; a folder's bytes
- :mod:`.run`     -- one soak on real processes
- :mod:`.report`  -- its figures as JSON, markdown and a PNG
"""
