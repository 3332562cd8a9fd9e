"""utm_toolkit.dynamics"""
