"""A page to look at a run: type a prompt, see its goal and the agent's rollout.

- :mod:`.inputs`: the page's prompts (text, uploaded 8-frame videos) checked where they enter;
- :mod:`.jobs`: one background worker, one job at a time;
- :mod:`.session`: what the page shows (goal pictures, rollouts, the comparison);
- :mod:`.app`: the Starlette routes, served by uvicorn (``founder-gym serve``).
"""
