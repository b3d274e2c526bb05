"""android_stub"""
