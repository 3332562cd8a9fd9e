"""utm_toolkit.control"""
