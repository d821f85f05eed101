"""EAI (Embodied Agent Interface) VirtualHome action sequencing: its files, tasks and verdicts.

Design notes: docs/design/eai.md. ``parse`` reads EAI's outputs files and replies, ``prompts``
builds its prompts; ``tasks`` loads its task set, ``compat`` reproduces eai-eval 1.0.5's
verdicts and ``corrected`` is vheval's evaluation beside them.
"""
