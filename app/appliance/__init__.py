"""Running as a boot-to-run appliance: systemd notify/watchdog, doctor checks, start-up timing."""
