"""Behavioural cloning: demonstrations, the dataset format, the cloning trainer, DAgger, and
saved policies as opponents. The expert is always passed in: bc never imports the autopilot.
"""
