"""utm_toolkit.viz"""
