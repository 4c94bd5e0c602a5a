"""Scenario parameter files, launch files, the experiment runner, MCAP recording and replay,
reports and plots."""
