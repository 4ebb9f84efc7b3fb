"""A read-only live view of a running deployment: ``opportune observe``."""
